"""lineloc.camera: the omni-directional camera heading node (paper Sec. III.B) on real images.

model: the camera's geometry (equiangular catadioptric, unwrapping); detect: the paper's
detector (noise filter, red area, grey, Hough) -> the landmark's bearing; heading: bearing ->
robot heading; node: CameraHeading frames on python-can. docs/camera.md.
"""
