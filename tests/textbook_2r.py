"""The planar elbow arm of the catalogue (``planar_2r``) in closed form, from the textbook, not from eombench.

M. W. Spong, S. Hutchinson, M. Vidyasagar, *Robot Modeling and Control*, Wiley
2006, the planar elbow manipulator of the dynamics chapter: two revolute joints
about z, link lengths ``l1``, ``l2``, centres of mass at ``lc1``, ``lc2`` along
the links, central moments ``I1``, ``I2`` about z, gravity ``−g`` along y.

.. math::

    d_{11} = m_1 l_{c1}^2 + m_2 (l_1^2 + l_{c2}^2 + 2 l_1 l_{c2} \\cos q_2) + I_1 + I_2, \\quad
    d_{12} = m_2 (l_{c2}^2 + l_1 l_{c2} \\cos q_2) + I_2, \\quad d_{22} = m_2 l_{c2}^2 + I_2

with ``h = −m2 l1 lc2 sin q2`` the Christoffel symbols ``c_121 = c_211 = c_221 = h``,
``c_112 = −h`` (all others zero), and the gravity torques
``φ1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2)``, ``φ2 = m2 lc2 g cos(q1 + q2)``.
In the handout's form (10.9): ``a = d``, ``Γ_αβ,γ = c_αβγ``, ``Q = −φ``.
"""

from __future__ import annotations

import sympy as sp


def planar_2r_textbook(robot, q):
    """``(a, Γ, Q)`` of the catalogue's ``planar_2r`` as sympy expressions, 0-based.

    ``robot`` supplies the parameter symbols (by name), ``q`` the two coordinate
    symbols.  ``cos(q1 + q2)`` is written out, so that every trigonometric
    function has a single coordinate as its argument.
    """
    p = {str(s): s for s in robot.parameters}
    m1, m2, l1, lc1, lc2, I1, I2, g = (p[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g"))
    c1, s1, c2, s2 = sp.cos(q[0]), sp.sin(q[0]), sp.cos(q[1]), sp.sin(q[1])
    c12 = c1 * c2 - s1 * s2
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    h = -m2 * l1 * lc2 * s2
    zero = sp.S.Zero
    gamma = [[[zero, -h], [h, zero]],        # Γ[0][0][γ], Γ[0][1][γ]
             [[h, zero], [h, zero]]]         # Γ[1][0][γ], Γ[1][1][γ]
    phi = [(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12]
    return [[d11, d12], [d12, d22]], gamma, [-phi[0], -phi[1]]
