//! Robot kinematics: URDF serial chains (KUKA LBR iiwa), forward and inverse kinematics, and the Schunk SDH hand.
