# A valid spec over common/map.toml.
sensors: person

assumptions:
  initially a
  always eventually not person

guarantees:
  initially heading(a)
  always eventually b
