# C types for mapping.py when it is compiled (Cython's augmenting declarations; the .py
# stays the source that runs without Cython). Only floats that the source forms as floats
# are C doubles; the limits and options of the mapping stay objects (a parameter may be
# an int, which min/max return as it is: the saturated command, delta_s and delta_r in
# CommandMap.solve, is not typed).
cimport cython


@cython.locals(co0=cython.double, co1=cython.double, co2=cython.double, det=cython.double, m0=cython.double,
               m1=cython.double, m2=cython.double, x=cython.double, y=cython.double)
cpdef tuple _solve3(double a, double b, double c, double d, double e, double f, double g, double h, double i,
                    double r0, double r1, double r2)

@cython.locals(lin=cython.double, quad=cython.double, demand=cython.double)
cpdef double _start_surface(double d, double l0, double l1, double l2, double q0, double q1, double q2) except? -1.0

@cython.locals(a0=cython.double, a1=cython.double, a2=cython.double, a3=cython.double, a4=cython.double,
               a5=cython.double,
               X0=cython.double, X1=cython.double, X2=cython.double, X3=cython.double, X4=cython.double,
               X5=cython.double, Y0=cython.double, Y1=cython.double, Y2=cython.double, Y3=cython.double,
               Y4=cython.double, Y5=cython.double, Z0=cython.double, Z1=cython.double, Z2=cython.double,
               Z3=cython.double, Z4=cython.double, Z5=cython.double, K0=cython.double, K1=cython.double,
               K2=cython.double, K3=cython.double, K4=cython.double, K5=cython.double, M0=cython.double,
               M1=cython.double, M2=cython.double, M3=cython.double, M4=cython.double, M5=cython.double,
               N0=cython.double, N1=cython.double, N2=cython.double, N3=cython.double, N4=cython.double,
               N5=cython.double)
cpdef tuple _full_row(double qq, object row, object C)


cdef class CommandMap:
    cdef public double _arm, _arm0
    cdef public tuple _C
    cdef public object _floor2, _tol, _iterations, _recompute, _t_max, _s_max

    @cython.locals(x=cython.double, u_eff=cython.double)
    cpdef double pressure(self, double u, bint relative) except? -1.0

    @cython.locals(qq=cython.double, arm=cython.double,
                   a0=cython.double, a1=cython.double, a2=cython.double, b0=cython.double, b1=cython.double,
                   b2=cython.double, c0=cython.double, c1=cython.double, c2=cython.double,
                   X0=cython.double, X1=cython.double, X2=cython.double, X3=cython.double, X4=cython.double,
                   X5=cython.double, Y0=cython.double, Y1=cython.double, Y2=cython.double, Y3=cython.double,
                   Y4=cython.double, Y5=cython.double, Z0=cython.double, Z1=cython.double, Z2=cython.double,
                   Z3=cython.double, Z4=cython.double, Z5=cython.double, K0=cython.double, K1=cython.double,
                   K2=cython.double, K3=cython.double, K4=cython.double, K5=cython.double, M0=cython.double,
                   M1=cython.double, M2=cython.double, M3=cython.double, M4=cython.double, M5=cython.double,
                   N0=cython.double, N1=cython.double, N2=cython.double, N3=cython.double, N4=cython.double,
                   N5=cython.double)
    cpdef tuple command_rows(self, object r0, object t1, object t2, object target, object u, bint relative)

    @cython.locals(qq=cython.double, arm=cython.double)
    cpdef tuple command(self, object P, object target, object u, bint relative)

    @cython.locals(t0=cython.double, t1=cython.double, t2=cython.double,
                   a00=cython.double, a01=cython.double, b00=cython.double, b01=cython.double, c00=cython.double,
                   c01=cython.double, a10=cython.double, a11=cython.double, b10=cython.double, b11=cython.double,
                   c10=cython.double, c11=cython.double, a20=cython.double, a21=cython.double, b20=cython.double,
                   b21=cython.double, c20=cython.double, c21=cython.double,
                   T=cython.double, d0=cython.double, d1=cython.double, q0=cython.double, q1=cython.double,
                   s0=cython.double, s1=cython.double, g0=cython.double, g1=cython.double, e0=cython.double,
                   e1=cython.double, x0=cython.double, x1=cython.double, x2=cython.double, thrust=cython.double,
                   sat_s=bint, sat_r=bint)
    cpdef tuple solve(self, double p00, double p10, double p20, object row0, object row1, object row2,
                      object target, object u)
