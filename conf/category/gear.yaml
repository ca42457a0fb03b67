# Spur gears. Params in mm; see yodo/assets/gear.py for their meaning and limits.
# Test: 7 instances, as in the paper, diverse in module, size, width, hub and lightening holes.
# Train: a disjoint set; `generator.count` adds seeded random training gears.
name: gear
symmetry_step_deg: 5.0
generator:
  count: 0
  seed: 0
test:
  - {name: gear1, module_mm: 1.0, teeth: 40, face_width_mm: 8.0, bore_diameter_mm: 8.0}
  - {name: gear2, module_mm: 1.5, teeth: 24, face_width_mm: 12.0, bore_diameter_mm: 10.0, hub_diameter_mm: 20.0, hub_length_mm: 8.0}
  - {name: gear3, module_mm: 2.0, teeth: 18, face_width_mm: 15.0, bore_diameter_mm: 12.0}
  - {name: gear4, module_mm: 0.8, teeth: 50, face_width_mm: 6.0, bore_diameter_mm: 6.0, lightening_holes: 5, lightening_hole_diameter_mm: 6.0}
  - {name: gear5, module_mm: 1.25, teeth: 30, face_width_mm: 10.0, bore_diameter_mm: 8.0, hub_diameter_mm: 13.0, hub_length_mm: 6.0, lightening_holes: 4, lightening_hole_diameter_mm: 3.5}
  - {name: gear6, module_mm: 1.0, teeth: 20, face_width_mm: 10.0, bore_diameter_mm: 6.0, hub_diameter_mm: 12.0, hub_length_mm: 10.0}
  - {name: gear7, module_mm: 2.0, teeth: 14, face_width_mm: 20.0, bore_diameter_mm: 10.0}
train:
  - {name: gear_train01, module_mm: 1.0, teeth: 30, face_width_mm: 10.0, bore_diameter_mm: 8.0}
  - {name: gear_train02, module_mm: 1.0, teeth: 44, face_width_mm: 6.0, bore_diameter_mm: 10.0, lightening_holes: 6, lightening_hole_diameter_mm: 7.0}
  - {name: gear_train03, module_mm: 1.5, teeth: 20, face_width_mm: 14.0, bore_diameter_mm: 8.0}
  - {name: gear_train04, module_mm: 1.5, teeth: 28, face_width_mm: 8.0, bore_diameter_mm: 12.0, hub_diameter_mm: 22.0, hub_length_mm: 6.0}
  - {name: gear_train05, module_mm: 2.0, teeth: 16, face_width_mm: 12.0, bore_diameter_mm: 8.0, hub_diameter_mm: 16.0, hub_length_mm: 8.0}
  - {name: gear_train06, module_mm: 2.0, teeth: 20, face_width_mm: 18.0, bore_diameter_mm: 14.0}
  - {name: gear_train07, module_mm: 0.8, teeth: 36, face_width_mm: 5.0, bore_diameter_mm: 6.0}
  - {name: gear_train08, module_mm: 0.8, teeth: 44, face_width_mm: 8.0, bore_diameter_mm: 8.0, hub_diameter_mm: 14.0, hub_length_mm: 5.0, lightening_holes: 4, lightening_hole_diameter_mm: 3.0}
  - {name: gear_train09, module_mm: 1.25, teeth: 22, face_width_mm: 12.0, bore_diameter_mm: 6.0, hub_diameter_mm: 12.0, hub_length_mm: 8.0}
  - {name: gear_train10, module_mm: 1.25, teeth: 34, face_width_mm: 7.0, bore_diameter_mm: 10.0, lightening_holes: 5, lightening_hole_diameter_mm: 5.0}
  - {name: gear_train11, module_mm: 1.0, teeth: 16, face_width_mm: 16.0, bore_diameter_mm: 6.0}
  - {name: gear_train12, module_mm: 1.5, teeth: 26, face_width_mm: 10.0, bore_diameter_mm: 10.0, lightening_holes: 3, lightening_hole_diameter_mm: 5.0}
