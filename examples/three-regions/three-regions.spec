# The example of the paper's Fig. 1: start in r1, visit r2; if a person is seen in r1, stay in
# r1; assume infinitely often no person, and no person outside r1.

sensors: person

assumptions:
  initially r1
  always next(not r1) -> next(not person)   # no person outside r1
  always eventually not person              # infinitely often no person

guarantees:
  initially heading(r1)                     # the robot starts at rest in r1
  # A person seen while the robot waits in r1 keeps it there. (Reacting also after it has
  # set off would let the environment hold it in r1 forever: motions take arbitrarily long.)
  always heading(r1) and next(r1 and person) -> next(heading(r1))
  always eventually r2                      # visit r2
  # ... and remain there: the controller of Fig. 1a, which the paper says the task leads to.
  # (Without this line the synthesized strategy happens to pass through r2 and loop via r3.)
  # A unicycle cannot stay inside r2; the adapted abstraction lets the environment carry the
  # robot out to r3 while it keeps heading for r2 (Fig. 1b's loop), so the line stays valid.
  always next(r2) -> next(heading(r2))
