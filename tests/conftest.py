"""Test-session set-up: choose MuJoCo's OpenGL backend before any test imports mujoco."""

from prompt2craft.physics.render import configure_gl

configure_gl()  # MUJOCO_GL is read once, at mujoco's first import
