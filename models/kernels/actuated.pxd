# C types for actuated.py when it is compiled (Cython's augmenting declarations; the .py
# stays the source that runs without Cython). Scalars the source forms as floats are C
# doubles; what a method returns or keeps (tuples, lists) stays as the source builds it.
cimport cython


cdef class Memoryless:
    pass


cdef class Frame:
    cdef public tuple M, M_C, M_inv
    cdef public object M_A_lin, linear, quadratic, products, restoring

    @cython.locals(theta=cython.double, psi=cython.double, phi=cython.double, u=cython.double, v=cython.double,
                   w=cython.double, p=cython.double, q=cython.double, r=cython.double, cth=cython.double,
                   cphi=cython.double, sphi=cython.double, sth=cython.double, cpsi=cython.double,
                   spsi=cython.double, tth=cython.double, sec=cython.double, T21=cython.double, T22=cython.double,
                   cx=cython.double, cy=cython.double, cz=cython.double, r00=cython.double, r01=cython.double,
                   r02=cython.double, r10=cython.double, r11=cython.double, r12=cython.double, r20=cython.double,
                   r21=cython.double, r22=cython.double)
    cpdef tuple measure(self, object eta, object nu, object eta_d, object eta_d_dot, object v_c)

    @cython.locals(phi_dot=cython.double, theta_dot=cython.double, sec2=cython.double)
    cpdef tuple t_dot(self, double cphi, double sphi, double sth, double tth, double sec, double p, double q,
                      double r)

    @cython.locals(wb=cython.double, n_wb=cython.double, n_y=cython.double, z_=cython.double, x_=cython.double,
                   n_x=cython.double, y_=cython.double)
    cpdef tuple restoring_force(self, double cphi, double sphi, double cth, double sth)

    @cython.locals(n0=cython.double, n1=cython.double, n2=cython.double, U=cython.double, i=cython.Py_ssize_t,
                   j=cython.Py_ssize_t, a=cython.Py_ssize_t, b=cython.Py_ssize_t, c=cython.double, acc=list)
    cpdef list damping_times(self, object nu_r, object w)

    @cython.locals(n0=cython.double, n1=cython.double, n2=cython.double, n3=cython.double, n4=cython.double,
                   n5=cython.double, a0=cython.double, a1=cython.double, a2=cython.double, b0=cython.double,
                   b1=cython.double, b2=cython.double, x=cython.double, y=cython.double, z=cython.double,
                   k=cython.double, m=cython.double, n=cython.double,
                   A0=cython.double, A1=cython.double, A2=cython.double, A3=cython.double, A4=cython.double,
                   A5=cython.double, B0=cython.double, B1=cython.double, B2=cython.double, B3=cython.double,
                   B4=cython.double, B5=cython.double, C0=cython.double, C1=cython.double, C2=cython.double,
                   C3=cython.double, C4=cython.double, C5=cython.double, D0=cython.double, D1=cython.double,
                   D2=cython.double, D3=cython.double, D4=cython.double, D5=cython.double, E0=cython.double,
                   E1=cython.double, E2=cython.double, E3=cython.double, E4=cython.double, E5=cython.double,
                   F0=cython.double, F1=cython.double, F2=cython.double, F3=cython.double, F4=cython.double,
                   F5=cython.double)
    cpdef tuple coriolis_times(self, object nu_r, object w)

    @cython.locals(cphi=cython.double, sphi=cython.double, cth=cython.double, sth=cython.double,
                   r00=cython.double, r01=cython.double, r02=cython.double, t11=cython.double, t12=cython.double,
                   t20=cython.double, t21=cython.double, t22=cython.double,
                   ev0=cython.double, ev1=cython.double, ev2=cython.double, ev3=cython.double, ev4=cython.double,
                   ev5=cython.double, wl0=cython.double, wl1=cython.double, wl2=cython.double, wa0=cython.double,
                   wa1=cython.double, wa2=cython.double, p=cython.double, q=cython.double, r=cython.double,
                   z0=cython.double, z1=cython.double, z2=cython.double, z3=cython.double, z4=cython.double,
                   z5=cython.double, td01=cython.double, td02=cython.double, td11=cython.double,
                   td12=cython.double, td21=cython.double, td22=cython.double, d0=cython.double, d1=cython.double,
                   d2=cython.double, y0=cython.double, y1=cython.double, y2=cython.double, y3=cython.double,
                   y4=cython.double, y5=cython.double,
                   r10=cython.double, r11=cython.double, r12=cython.double, r20=cython.double, r21=cython.double,
                   r22=cython.double, M00=cython.double, M01=cython.double, M02=cython.double, M03=cython.double,
                   M04=cython.double, M05=cython.double, M10=cython.double, M11=cython.double, M12=cython.double,
                   M13=cython.double, M14=cython.double, M15=cython.double, M20=cython.double, M21=cython.double,
                   M22=cython.double, M23=cython.double, M24=cython.double, M25=cython.double, M30=cython.double,
                   M31=cython.double, M32=cython.double, M33=cython.double, M34=cython.double, M35=cython.double,
                   M40=cython.double, M41=cython.double, M42=cython.double, M43=cython.double, M44=cython.double,
                   M45=cython.double, M50=cython.double, M51=cython.double, M52=cython.double, M53=cython.double,
                   M54=cython.double, M55=cython.double, m00=cython.double, m01=cython.double, m02=cython.double,
                   m03=cython.double, m04=cython.double, m05=cython.double, m10=cython.double, m11=cython.double,
                   m12=cython.double, m13=cython.double, m14=cython.double, m15=cython.double, m20=cython.double,
                   m21=cython.double, m22=cython.double, m23=cython.double, m24=cython.double, m25=cython.double)
    cpdef tuple rows_terms(self, object m, object td, object vel, bint rows)
