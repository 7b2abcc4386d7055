# Planar two-link (elbow) arm driven through gearboxes: the planar_2r of the catalogue with what its joints
# add to the rigid bodies — an example of the table format's optional columns (not a catalogue entry).
#
# armature: the reflected inertia I_a = G^2 I_m of each joint's rotor (kg m^2): a motor of rotor inertia
#   I_m = 2e-5 kg m^2 behind a gearbox of ratio G = 50 gives 0.05; it adds to the diagonal a_11, a_22 of the
#   metric tensor (10.8).
# damping: viscous friction f_v (N m s/rad), the generalized force -f_v qdot in Q (10.10).
# friction: dry (Coulomb) friction f_c (N m), the generalized force -f_c sgn(qdot) in Q (10.10), sgn 0 = 0.
# Each is a parameter here, so that eombench explain and derive show the symbols; a number works too.
name: geared_2r
convention: standard
reference: planar elbow manipulator (Spong, Hutchinson & Vidyasagar 2006) with geared joints
parameters: {m1: 1.0, m2: 1.0, l1: 1.0, l2: 1.0, lc1: 0.5, lc2: 0.5, I1: 1/12, I2: 1/12, g: 9.81,
             Ia1: 0.05, Ia2: 0.02, fv1: 0.4, fv2: 0.2, fc1: 0.15, fc2: 0.05}
gravity: [0, -g, 0]
joints:
  - {name: joint1, type: R, theta: 0, d: 0, a: l1, alpha: 0,
     mass: m1, com: [lc1 - l1, 0, 0], inertia: [I1/10, I1, I1, 0, 0, 0],
     armature: Ia1, damping: fv1, friction: fc1}
  - {name: joint2, type: R, theta: 0, d: 0, a: l2, alpha: 0,
     mass: m2, com: [lc2 - l2, 0, 0], inertia: [I2/10, I2, I2, 0, 0, 0],
     armature: Ia2, damping: fv2, friction: fc2}
