# m_a_b is the memory the adaptation adds for the moves from a to b
sensors: m_a_b
guarantees:
  always eventually b
