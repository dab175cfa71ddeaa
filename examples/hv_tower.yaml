# High-voltage tower: insulators and conductors along three horizontal lines; the central one higher to clear the tower top.
# Generated coordinates near Madrid; heights are above the take-off point.
id: hv-tower-0001
description: 'High-voltage tower: insulators and conductors along three horizontal lines; the central one higher to clear
  the tower top.'
takeoff:
  latitude_deg: 40.453
  longitude_deg: -3.727
  altitude_amsl_m: 655.0
landing:
  latitude_deg: 40.452954973
  longitude_deg: -3.727
  height_above_takeoff_m: 0.0
vehicle:
  id: dji-m210-1
  model: dji_s1000
  safety_margin_m: 1.5
  min_height_above_takeoff_m: 2.0
  max_upward_tilt_deg: 30.0
  cruise_speed_m_s: 4.0
  vertical_speed_m_s: 2.0
  yaw_rate_deg_s: 45.0
  sensors:
  - id: rgb
    kind: optical
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 70.0
    vertical_fov_deg: 50.0
  - id: ir
    kind: thermal
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 45.0
    vertical_fov_deg: 35.0
obstacles:
- id: tower-body
  shape:
    kind: pyramid
    base_vertices:
    - latitude_deg: 40.453243147
      longitude_deg: -3.726563816
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.453243147
      longitude_deg: -3.726493083
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.45329718
      longitude_deg: -3.726493083
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.45329718
      longitude_deg: -3.726563816
      height_above_takeoff_m: 0.0
    apex:
      latitude_deg: 40.453270164
      longitude_deg: -3.72652845
      height_above_takeoff_m: 40.0
- id: span-cable-west
  shape:
    kind: catenary
    start:
      latitude_deg: 40.453243148
      longitude_deg: -3.726675809
      height_above_takeoff_m: 24.0
    end:
      latitude_deg: 40.453243147
      longitude_deg: -3.72747155
      height_above_takeoff_m: 24.0
    sag_m: 4.0
- id: span-cable-east
  shape:
    kind: catenary
    start:
      latitude_deg: 40.453243147
      longitude_deg: -3.72638109
      height_above_takeoff_m: 24.0
    end:
      latitude_deg: 40.45324314
      longitude_deg: -3.725585349
      height_above_takeoff_m: 24.0
    sag_m: 4.0
no_fly_volumes:
- id: substation
  footprint:
  - latitude_deg: 40.453540327
    longitude_deg: -3.727707328
  - latitude_deg: 40.453540329
    longitude_deg: -3.727353664
  - latitude_deg: 40.453810494
    longitude_deg: -3.727353666
  - latitude_deg: 40.453810492
    longitude_deg: -3.727707331
  floor_m: -10.0
  ceiling_m: 60.0
inspections:
- id: south-conductors
  shape:
    kind: line
    start:
      latitude_deg: 40.453243148
      longitude_deg: -3.726669915
      height_above_takeoff_m: 24.0
    end:
      latitude_deg: 40.453243147
      longitude_deg: -3.726386985
      height_above_takeoff_m: 24.0
  standoff:
    min_m: 6.0
    max_m: 8.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -45.0
    yaw_deg: 0.0
  processes:
  - id: south-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 1.0
  - id: south-ir
    sensor_id: ir
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
- id: earth-wire
  shape:
    kind: line
    start:
      latitude_deg: 40.453270164
      longitude_deg: -3.72662276
      height_above_takeoff_m: 42.0
    end:
      latitude_deg: 40.453270163
      longitude_deg: -3.726434139
      height_above_takeoff_m: 42.0
  standoff:
    min_m: 6.0
    max_m: 8.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -45.0
    yaw_deg: 0.0
  processes:
  - id: earth-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 1.0
  - id: earth-ir
    sensor_id: ir
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
- id: north-conductors
  shape:
    kind: line
    start:
      latitude_deg: 40.453297181
      longitude_deg: -3.726669915
      height_above_takeoff_m: 24.0
    end:
      latitude_deg: 40.45329718
      longitude_deg: -3.726386984
      height_above_takeoff_m: 24.0
  standoff:
    min_m: 6.0
    max_m: 8.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -45.0
    yaw_deg: 180.0
  processes:
  - id: north-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 1.0
  - id: north-ir
    sensor_id: ir
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 2.0
visit_order: pattern
