guarantees:
  heading(a) -> a
