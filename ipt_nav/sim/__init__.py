"""Simulated Pioneer-like robot in MuJoCo worlds described by YAML files.

``world`` (schema, validation, random worlds) and ``textures`` need only numpy
and cv2; ``model``, ``render`` and the tools built on them import mujoco, which
is used nowhere else in ipt_nav.
"""
