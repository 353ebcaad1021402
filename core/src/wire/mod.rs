//! The robot command protocol: versioned messages in checksummed, sequence-numbered frames.
