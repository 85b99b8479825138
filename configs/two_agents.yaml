# fig:frames_objects: a (5-DoF) reaches the elbow of b (3-DoF), b reaches the hand of a; each models the other
steps: 600
