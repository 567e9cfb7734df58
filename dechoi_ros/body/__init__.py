"""Skeleton, rotations, forward kinematics and the body model (SMPL-X or the shipped mannequin)."""
