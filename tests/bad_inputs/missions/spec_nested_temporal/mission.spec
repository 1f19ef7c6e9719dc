guarantees:
  always a -> eventually b
