sensors: a
guarantees:
  always eventually b
