# Specification 1 of DeCastro, Raman and Kress-Gazit (ICRA 2015), Sec. V:
# inspect the structure, marking any found defect by remaining at its target.
#
# Regions (inspection.toml): r1 - target1 - r12 - target2 - r23 - target3 - r34 - target4.
# A region name means "the robot is in it"; heading(r) means "the controller toward r is active".

sensors: defect1, defect2, defect3, defect4

assumptions:
  # 1. Start in R1 (with no defect seen yet).
  initially r1 and not (defect1 or defect2 or defect3 or defect4)

  # 5. Only defect_i if in T_i or its immediate neighbours (no false alarms).
  always next(defect1) -> next(r1 or target1 or r12)
  always next(defect2) -> next(r12 or target2 or r23)
  always next(defect3) -> next(r23 or target3 or r34)
  always next(defect4) -> next(r34 or target4)

  # 6. At most one defect at a time (mutual exclusion).
  always next(defect1) -> not next(defect2 or defect3 or defect4)
  always next(defect2) -> not next(defect1 or defect3 or defect4)
  always next(defect3) -> not next(defect1 or defect2 or defect4)
  always next(defect4) -> not next(defect1 or defect2 or defect3)

guarantees:
  # 2. If no defects, visit targets T1, T2, T3, T4 (infinitely often).
  always eventually (defect1 or defect2 or defect3 or defect4) or target1
  always eventually (defect1 or defect2 or defect3 or defect4) or target2
  always eventually (defect1 or defect2 or defect3 or defect4) or target3
  always eventually (defect1 or defect2 or defect3 or defect4) or target4

  # 3. If defect_i, visit T_i (mark the target by remaining there).
  always eventually defect1 -> target1
  always eventually defect2 -> target2
  always eventually defect3 -> target3
  always eventually defect4 -> target4

  # 4. If defect_i, never enter any T_j, j != i (disambiguation): neither be there nor head there.
  always next(defect1) -> not next(target2 or target3 or target4 or
                                   heading(target2) or heading(target3) or heading(target4))
  always next(defect2) -> not next(target1 or target3 or target4 or
                                   heading(target1) or heading(target3) or heading(target4))
  always next(defect3) -> not next(target1 or target2 or target4 or
                                   heading(target1) or heading(target2) or heading(target4))
  always next(defect4) -> not next(target1 or target2 or target3 or
                                   heading(target1) or heading(target2) or heading(target3))
