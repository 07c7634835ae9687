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
                   cx=cython.double, cy=cython.double, cz=cython.double)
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
                   k=cython.double, m=cython.double, n=cython.double)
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
                   y4=cython.double, y5=cython.double)
    cpdef tuple rows_terms(self, object m, object td, object vel, bint rows)
