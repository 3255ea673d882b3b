// Unit box [0,1]^3 (m), tetrahedralized by Gmsh. No physical groups, so Gmsh
// writes every element (points, lines, triangles, tets) and the reader must skip
// the non-tets; every tet's attribute is 0.
SetFactory("OpenCASCADE");
Box(1) = {0, 0, 0, 1, 1, 1};
MeshSize{ PointsOf{ Volume{1}; } } = 0.4;
Mesh.RandomSeed = 1;
