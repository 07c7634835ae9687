# C types for guidance.py when it is compiled (Cython's augmenting declarations; the .py
# stays the source that runs without Cython). The parameters of the laws are floats (the
# guidance's parameters are converted to float when they are checked); scalars the source
# forms as floats are C doubles; what is returned or kept stays as the source builds it.
cimport cython


@cython.locals(cpsi=cython.double, spsi=cython.double, cth=cython.double, sth=cython.double, a=cython.double)
cpdef tuple track_errors(double dx, double dy, double dz, double theta_p, double psi_p)


cdef class _Plane:
    cdef public object law
    cdef public double lookahead, sigma, gamma, max_estimate, max_correction

    @cython.locals(c=cython.double)
    cpdef double correction(self, double e, double integral, double sign, double offset) except? -1.0

    @cython.locals(s=cython.double, rate=cython.double)
    cpdef double integral_rate(self, double e, double integral) except? -1.0


cdef class GuidanceKernel:
    cdef public object law
    cdef public _Plane _lateral, _vertical
    cdef public tuple _filter
    cdef public bint _feedforward, _active, _vertical_on, _lateral_on
    cdef public double _min_speed
    cdef public object _path

    @cython.locals(theta_p=cython.double, psi_p=cython.double, c_a=cython.double, c_x=cython.double,
                   c_v=cython.double, u_p=cython.double, u_a=cython.double)
    cpdef tuple _crab(self, object path, object v_c)

    @cython.locals(x_e=cython.double, y_e=cython.double, z_e=cython.double, ff_theta=cython.double,
                   ff_psi=cython.double)
    cpdef tuple _evaluation(self, double int_h, double int_v, object eta, object path, object v_c)

    cpdef list evaluate(self, object state, object eta, object path, object v_c=*)

    @cython.locals(w=cython.double, k=cython.double, rate_max=cython.double, accel_max=cython.double,
                   jerk=cython.double, x_next=cython.double, v_next=cython.double, a_next=cython.double)
    cpdef tuple _filter_step(self, double x, double v, double a, double r, double h)

    @cython.locals(y_e=cython.double, z_e=cython.double, c_theta=cython.double, c_psi=cython.double,
                   int_h=cython.double, int_v=cython.double)
    cpdef list advance(self, object state, object out, double h)
