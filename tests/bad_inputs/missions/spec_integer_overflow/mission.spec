sensors: level: 0...3
guarantees:
  always level + 170141183460469231731687303715884105727 + 1 > 2
