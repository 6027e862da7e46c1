"""The iBUG 300-W 68-point markup that dlib's face alignment follows (0-based indices): jaw 0-16,
brows 17-26, nose 27-35 (tip 30), the person's right eye 36-41, left eye 42-47, mouth 48-67. Each
eye runs outer corner, two upper-lid points, inner corner, two lower-lid points."""

__all__ = ["LEFT_EYE", "NOSE_TIP", "N_LANDMARKS", "RIGHT_EYE"]

N_LANDMARKS = 68
RIGHT_EYE = slice(36, 42)
LEFT_EYE = slice(42, 48)
NOSE_TIP = 30
