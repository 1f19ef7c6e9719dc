guarantees:
  eventually b
