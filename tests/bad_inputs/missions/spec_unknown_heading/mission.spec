guarantees:
  initially heading(a)
  always eventually heading(bb)
