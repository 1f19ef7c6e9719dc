assumptions:
  always next(heading(a)) -> next(a)
guarantees:
  always eventually b
