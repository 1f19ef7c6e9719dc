sensors: person, door, person
guarantees:
  always eventually b
