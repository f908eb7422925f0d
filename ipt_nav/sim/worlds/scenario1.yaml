# Paper scenario 1: a room full of regular and irregular obstacles, with
# shadows (two ceiling lights casting them) and inter-reflections (a slightly
# reflective floor). A paper sheet and a mat lie on the floor: they are floor.
name: scenario1
description: Room with boxes, bins and irregular obstacles, shadows and inter-reflections.
size_m: [7.0, 6.0]
floor: {texture: terrazzo, color: [0.62, 0.57, 0.5], scale_m: 1.2, reflectance: 0.08,
        specular: 0.3, shininess: 0.4, seed: 11}
walls: {height_m: 1.2, texture: plaster, color: [0.82, 0.8, 0.74], seed: 12}
ambient: 0.4
lights:
  - {pos: [-1.0, 0.5, 2.8], diffuse: 0.55, shadows: true}
  - {pos: [1.8, -1.0, 2.8], diffuse: 0.45, shadows: true}
obstacles:
  - {type: box, pos: [-1.2, 0.25], size: [0.45, 0.4, 0.5], yaw_deg: 15, texture: print,
     color: [0.7, 0.55, 0.35], seed: 1}
  - {type: box, pos: [0.6, 1.6], size: [0.6, 0.4, 0.35], yaw_deg: -30, texture: print,
     color: [0.5, 0.6, 0.7], seed: 2}
  - {type: cylinder, pos: [0.2, -1.0], radius: 0.18, height: 0.6, texture: wood,
     color: [0.45, 0.3, 0.2], seed: 3}
  - {type: irregular, pos: [1.6, 0.2], radius: 0.35, height: 0.55, texture: print,
     color: [0.6, 0.6, 0.5], seed: 4}
  - {type: irregular, pos: [-0.5, -2.1], radius: 0.3, height: 0.4, texture: wood,
     color: [0.5, 0.4, 0.3], seed: 5}
  - {type: box, pos: [2.6, -1.9], size: [0.5, 0.5, 0.8], yaw_deg: 40, texture: tiles,
     color: [0.75, 0.75, 0.7], seed: 6}
  - {type: cylinder, pos: [-2.3, 1.9], radius: 0.12, height: 0.9, texture: print,
     color: [0.3, 0.5, 0.3], seed: 7}
  - {type: wall, from: [2.3, 1.0], to: [2.3, 2.4], thickness: 0.1, height: 1.0,
     texture: print, color: [0.6, 0.6, 0.65], seed: 8}
flat_items:
  - {type: sheet, pos: [-2.0, -0.1], size: [0.21, 0.297], yaw_deg: 20}
  - {type: mat, pos: [0.4, 0.3], size: [0.9, 0.6], texture: tiles, color: [0.35, 0.3, 0.45],
     seed: 9}
robot: {start: [-2.9, 0.0, 0.0]}
