sensors: person

assumptions:
  always eventually not persn
guarantees:
  always eventually b
