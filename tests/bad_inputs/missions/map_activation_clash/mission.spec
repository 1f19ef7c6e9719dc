guarantees:
  always eventually a_a
