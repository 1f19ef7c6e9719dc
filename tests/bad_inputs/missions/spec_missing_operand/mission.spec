guarantees:
  always a ->
