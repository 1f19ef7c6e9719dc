guarantees:
  always eventually c
