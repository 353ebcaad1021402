//! Readers and writers for clouds and meshes: PCD, PLY, OBJ, STL.
