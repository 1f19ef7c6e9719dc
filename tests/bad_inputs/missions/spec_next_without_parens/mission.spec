guarantees:
  always next a -> a
