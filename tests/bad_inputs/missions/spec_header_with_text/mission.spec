guarantees: always eventually b
