// Cylinder of radius 0.5 m and height 1 m along z, tetrahedralized by Gmsh.
// Physical volume 7 (the tets' attribute) and physical surface 3 (the side,
// written as triangles that the reader skips); with physical groups defined,
// Gmsh writes only these groups' elements, and their names in $PhysicalNames.
SetFactory("OpenCASCADE");
Cylinder(1) = {0, 0, 0, 0, 0, 1, 0.5};
MeshSize{ PointsOf{ Volume{1}; } } = 0.3;
Mesh.RandomSeed = 1;
Physical Volume("body", 7) = {1};
Physical Surface("side", 3) = {1};
