guarantees:
  always eventually a $ b
