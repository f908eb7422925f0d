# Paper scenario 2: a corridor with a very granulated, specular floor,
# columns along the walls and a few obstacles in the way.
name: scenario2
description: Corridor with a granulated specular floor, columns, walls and specularities.
size_m: [14.0, 2.8]
floor: {texture: terrazzo, color: [0.55, 0.52, 0.48], scale_m: 0.5, reflectance: 0.12,
        specular: 0.8, shininess: 0.8, seed: 21}
walls: {height_m: 2.0, texture: plaster, color: [0.78, 0.76, 0.7], specular: 0.4, seed: 26}
ambient: 0.35
lights:
  - {pos: [-4.5, 0.0, 2.5], diffuse: 0.4, specular: 0.6, shadows: true}
  - {pos: [0.0, 0.0, 2.5], diffuse: 0.4, specular: 0.6, shadows: false}
  - {pos: [4.5, 0.0, 2.5], diffuse: 0.4, specular: 0.6, shadows: false}
obstacles:
  - {type: box, pos: [-3.0, 1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: box, pos: [-3.0, -1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: box, pos: [1.0, 1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: box, pos: [1.0, -1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: box, pos: [5.0, 1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: box, pos: [5.0, -1.22], size: [0.35, 0.35, 2.0], texture: plain,
     color: [0.7, 0.68, 0.62]}
  - {type: cylinder, pos: [-4.3, 0.45], radius: 0.2, height: 0.7, texture: print,
     color: [0.3, 0.45, 0.6], seed: 22}
  - {type: box, pos: [-1.2, -0.5], size: [0.5, 0.4, 0.45], yaw_deg: 10, texture: print,
     color: [0.7, 0.55, 0.35], seed: 23}
  - {type: irregular, pos: [2.8, 0.55], radius: 0.3, height: 0.5, texture: wood,
     color: [0.5, 0.38, 0.28], seed: 24}
  - {type: wall, from: [6.2, -1.28], to: [6.2, -0.3], thickness: 0.12, height: 1.2,
     texture: plain, color: [0.8, 0.78, 0.72]}
flat_items:
  - {type: sheet, pos: [-5.2, -0.2], size: [0.21, 0.297], yaw_deg: 70}
  - {type: mat, pos: [0.0, 0.0], size: [1.2, 0.8], texture: tiles, color: [0.3, 0.35, 0.3],
     scale_m: 0.6, seed: 25}
robot: {start: [-6.4, 0.0, 0.0]}
