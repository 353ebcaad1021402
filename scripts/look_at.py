#!/usr/bin/env python3
"""Prints the camera optical-frame pose (x right, y down, z forward) looking from EYE at TARGET
with world z up, as tx,ty,tz,qw,qx,qy,qz for --camera-pose. Usage: look_at.py ex ey ez tx ty tz"""
import math, sys

def norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]

def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

def look(eye, target, up=(0.0, 0.0, 1.0)):
    f = norm([t - e for t, e in zip(target, eye)])
    x = norm(cross(f, up))
    y = cross(f, x)
    r = [[x[i], y[i], f[i]] for i in range(3)]
    w = math.sqrt(max(0.0, 1 + r[0][0] + r[1][1] + r[2][2])) / 2
    q = [w, (r[2][1] - r[1][2]) / (4 * w), (r[0][2] - r[2][0]) / (4 * w), (r[1][0] - r[0][1]) / (4 * w)]
    return ",".join("%.6f" % v for v in list(eye) + q)

a = [float(v) for v in sys.argv[1:7]]
print(look(a[:3], a[3:]))
