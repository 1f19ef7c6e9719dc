guarantees:
  always eventually heading a
