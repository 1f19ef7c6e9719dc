guarantees:
  always next(a and next(b)) -> b
