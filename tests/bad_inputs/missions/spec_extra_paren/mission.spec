guarantees:
  always eventually a or b)
