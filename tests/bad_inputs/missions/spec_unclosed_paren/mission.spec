guarantees:
  always eventually (a or b
  initially heading(a)
