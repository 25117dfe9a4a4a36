"""quadfront: all-quadrilateral meshes of planar domains (SRL-assisted advancing front)."""
