guarantees:
  always eventually
