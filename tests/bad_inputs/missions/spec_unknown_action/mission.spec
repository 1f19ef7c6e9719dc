actions: camera

guarantees:
  always eventually b and cam
