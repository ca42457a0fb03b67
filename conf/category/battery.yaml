# Cylindrical cells at real dimensions (diameter x overall length, mm, from common datasheets).
# See yodo/assets/battery.py. Test: 9 instances, as in the paper. Train: disjoint cell formats.
name: battery
symmetry_step_deg: 5.0
generator:
  count: 0
  seed: 0
test:
  - {name: battery1, diameter_mm: 10.5, length_mm: 44.5, nub_diameter_mm: 3.8, nub_height_mm: 0.8, wrap_step_mm: 0.15, wrap_step_length_mm: 1.0}  # AAA
  - {name: battery2, diameter_mm: 14.5, length_mm: 50.5, nub_diameter_mm: 5.5, nub_height_mm: 1.0, wrap_step_mm: 0.15, wrap_step_length_mm: 1.2}  # AA
  - {name: battery3, diameter_mm: 17.0, length_mm: 34.5, nub_diameter_mm: 7.0, nub_height_mm: 1.2}  # CR123A
  - {name: battery4, diameter_mm: 17.0, length_mm: 67.0, nub_diameter_mm: 6.0, nub_height_mm: 1.0, wrap_step_mm: 0.2, wrap_step_length_mm: 1.5}  # 4/3A
  - {name: battery5, diameter_mm: 18.4, length_mm: 65.2, nub_diameter_mm: 7.5, nub_height_mm: 0.6, wrap_step_mm: 0.1, wrap_step_length_mm: 0.8}  # 18650
  - {name: battery6, diameter_mm: 21.2, length_mm: 70.2, nub_diameter_mm: 8.0, nub_height_mm: 0.6, wrap_step_mm: 0.1, wrap_step_length_mm: 0.8}  # 21700
  - {name: battery7, diameter_mm: 22.0, length_mm: 43.0, nub_diameter_mm: 6.5, nub_height_mm: 0.9, wrap_step_mm: 0.2, wrap_step_length_mm: 1.5}  # sub-C
  - {name: battery8, diameter_mm: 26.2, length_mm: 50.0, nub_diameter_mm: 7.5, nub_height_mm: 1.5, wrap_step_mm: 0.2, wrap_step_length_mm: 1.8}  # C
  - {name: battery9, diameter_mm: 34.2, length_mm: 61.5, nub_diameter_mm: 9.5, nub_height_mm: 1.5, wrap_step_mm: 0.25, wrap_step_length_mm: 2.0}  # D
train:
  - {name: cell_aaaa, diameter_mm: 8.3, length_mm: 42.5, nub_diameter_mm: 3.0, nub_height_mm: 0.8}
  - {name: cell_n, diameter_mm: 12.0, length_mm: 30.2, nub_diameter_mm: 4.0, nub_height_mm: 1.0, wrap_step_mm: 0.15, wrap_step_length_mm: 1.0}
  - {name: cell_14500, diameter_mm: 14.0, length_mm: 50.0, nub_diameter_mm: 5.0, nub_height_mm: 0.5}
  - {name: cell_cr2, diameter_mm: 15.6, length_mm: 27.0, nub_diameter_mm: 6.0, nub_height_mm: 1.0}
  - {name: cell_16340, diameter_mm: 16.0, length_mm: 34.0, nub_diameter_mm: 6.5, nub_height_mm: 0.5, wrap_step_mm: 0.1, wrap_step_length_mm: 0.8}
  - {name: cell_2_3a, diameter_mm: 17.0, length_mm: 28.5, nub_diameter_mm: 6.0, nub_height_mm: 1.0, wrap_step_mm: 0.15, wrap_step_length_mm: 1.2}
  - {name: cell_a, diameter_mm: 17.0, length_mm: 50.0, nub_diameter_mm: 6.5, nub_height_mm: 1.2, wrap_step_mm: 0.2, wrap_step_length_mm: 1.5}
  - {name: cell_18350, diameter_mm: 18.0, length_mm: 35.0, nub_diameter_mm: 7.0, nub_height_mm: 0.6}
  - {name: cell_18500, diameter_mm: 18.3, length_mm: 50.0, nub_diameter_mm: 7.5, nub_height_mm: 0.6, wrap_step_mm: 0.1, wrap_step_length_mm: 0.8}
  - {name: cell_20700, diameter_mm: 20.0, length_mm: 70.0, nub_diameter_mm: 8.0, nub_height_mm: 0.6, wrap_step_mm: 0.1, wrap_step_length_mm: 0.8}
  - {name: cell_26650, diameter_mm: 26.5, length_mm: 65.4, nub_diameter_mm: 9.0, nub_height_mm: 0.8, wrap_step_mm: 0.15, wrap_step_length_mm: 1.2}
  - {name: cell_32650, diameter_mm: 32.2, length_mm: 67.7, nub_diameter_mm: 10.0, nub_height_mm: 1.0, wrap_step_mm: 0.2, wrap_step_length_mm: 1.5}
