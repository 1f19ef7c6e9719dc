guarantees:
  always eventually b # café
