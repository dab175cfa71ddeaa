# Photovoltaic field: four rows of panels tilted 30 deg to the south, thermal survey at constant tilt and yaw.
# Generated coordinates near Madrid; heights are above the take-off point.
id: solar-field-0001
description: 'Photovoltaic field: four rows of panels tilted 30 deg to the south, thermal survey at constant tilt and yaw.'
takeoff:
  latitude_deg: 40.453
  longitude_deg: -3.727
  altitude_amsl_m: 655.0
landing:
  latitude_deg: 40.453
  longitude_deg: -3.727
  height_above_takeoff_m: 0.0
vehicle:
  id: dji-m210-1
  model: generic_quad_5kg
  safety_margin_m: 1.5
  min_height_above_takeoff_m: 2.0
  max_upward_tilt_deg: 30.0
  cruise_speed_m_s: 4.0
  vertical_speed_m_s: 2.0
  yaw_rate_deg_s: 45.0
  sensors:
  - id: ir
    kind: thermal
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 45.0
    vertical_fov_deg: 35.0
obstacles: []
no_fly_volumes:
- id: inverter-house
  footprint:
  - latitude_deg: 40.45318011
    longitude_deg: -3.727058944
  - latitude_deg: 40.45318011
    longitude_deg: -3.727
  - latitude_deg: 40.453234143
    longitude_deg: -3.727
  - latitude_deg: 40.453234143
    longitude_deg: -3.727058944
  floor_m: -5.0
  ceiling_m: 6.0
inspections:
- id: panel-row-1
  shape:
    kind: polygon
    vertices:
    - latitude_deg: 40.453180109
      longitude_deg: -3.72747155
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.45318011
      longitude_deg: -3.727117887
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.453211306
      longitude_deg: -3.727117888
      height_above_takeoff_m: 2.5
    - latitude_deg: 40.453211305
      longitude_deg: -3.72747155
      height_above_takeoff_m: 2.5
  standoff:
    min_m: 8.0
    max_m: 10.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -60.0
    yaw_deg: 0.0
  processes:
  - id: row1-ir
    sensor_id: ir
    measurement_duration_s: 0.5
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
- id: panel-row-2
  shape:
    kind: polygon
    vertices:
    - latitude_deg: 40.453270164
      longitude_deg: -3.72747155
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.453270165
      longitude_deg: -3.727117888
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.453301361
      longitude_deg: -3.727117888
      height_above_takeoff_m: 2.5
    - latitude_deg: 40.45330136
      longitude_deg: -3.727471551
      height_above_takeoff_m: 2.5
  standoff:
    min_m: 8.0
    max_m: 10.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -60.0
    yaw_deg: 0.0
  processes:
  - id: row2-ir
    sensor_id: ir
    measurement_duration_s: 0.5
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
- id: panel-row-3
  shape:
    kind: polygon
    vertices:
    - latitude_deg: 40.453360219
      longitude_deg: -3.727471551
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.45336022
      longitude_deg: -3.727117888
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.453391416
      longitude_deg: -3.727117888
      height_above_takeoff_m: 2.5
    - latitude_deg: 40.453391415
      longitude_deg: -3.727471551
      height_above_takeoff_m: 2.5
  standoff:
    min_m: 8.0
    max_m: 10.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -60.0
    yaw_deg: 0.0
  processes:
  - id: row3-ir
    sensor_id: ir
    measurement_duration_s: 0.5
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
- id: panel-row-4
  shape:
    kind: polygon
    vertices:
    - latitude_deg: 40.453450274
      longitude_deg: -3.727471552
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.453450275
      longitude_deg: -3.727117888
      height_above_takeoff_m: 0.5
    - latitude_deg: 40.45348147
      longitude_deg: -3.727117888
      height_above_takeoff_m: 2.5
    - latitude_deg: 40.45348147
      longitude_deg: -3.727471552
      height_above_takeoff_m: 2.5
  standoff:
    min_m: 8.0
    max_m: 10.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -60.0
    yaw_deg: 0.0
  processes:
  - id: row4-ir
    sensor_id: ir
    measurement_duration_s: 0.5
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
visit_order: pattern
