# Paper scenario 3: bad illumination, strong reflections on a pale floor,
# white walls and lockers with few features.
name: scenario3
description: Dim room with a strongly reflective floor, white walls and plain lockers.
size_m: [7.0, 4.5]
floor: {texture: tiles, color: [0.72, 0.72, 0.7], scale_m: 1.2, reflectance: 0.35,
        specular: 0.9, shininess: 0.9, seed: 31}
walls: {height_m: 2.0, texture: plain, color: [0.95, 0.95, 0.93]}
ambient: 0.1
lights:
  - {pos: [0.5, 0.0, 2.6], diffuse: 0.3, specular: 0.8, shadows: true}
obstacles:
  - {type: box, pos: [-0.5, 1.95], size: [0.5, 0.45, 1.8], texture: plain,
     color: [0.75, 0.76, 0.78], specular: 0.6}
  - {type: box, pos: [0.02, 1.95], size: [0.5, 0.45, 1.8], texture: plain,
     color: [0.75, 0.76, 0.78], specular: 0.6}
  - {type: box, pos: [0.54, 1.95], size: [0.5, 0.45, 1.8], texture: plain,
     color: [0.75, 0.76, 0.78], specular: 0.6}
  - {type: box, pos: [2.9, -1.5], size: [0.5, 0.45, 1.8], yaw_deg: 90, texture: plain,
     color: [0.7, 0.7, 0.72], specular: 0.6}
  - {type: box, pos: [-0.8, -0.4], size: [0.45, 0.45, 0.45], yaw_deg: 25, texture: plain,
     color: [0.93, 0.93, 0.9]}
  - {type: cylinder, pos: [1.6, 0.5], radius: 0.15, height: 0.7, texture: plain,
     color: [0.2, 0.2, 0.22], specular: 0.8}
  - {type: irregular, pos: [1.0, -1.4], radius: 0.3, height: 0.45, texture: wood,
     color: [0.45, 0.35, 0.25], seed: 32}
flat_items:
  - {type: sheet, pos: [-1.9, 0.4], size: [0.21, 0.297], yaw_deg: 5}
robot: {start: [-2.9, 0.0, 0.0]}
