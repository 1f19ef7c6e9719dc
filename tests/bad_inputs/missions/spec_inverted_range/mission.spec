sensors: level: 3...1
guarantees:
  always eventually b
