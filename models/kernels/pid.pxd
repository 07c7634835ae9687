# C types for pid.py when it is compiled (Cython's augmenting declarations; the .py stays
# the source that runs without Cython). Scalars the source forms as floats are C doubles;
# what is returned or kept stays as the source builds it.
cimport cython

from .mapping cimport CommandMap


cdef class PIDKernel:
    cdef public object law
    cdef public CommandMap _map
    cdef public tuple _K_P, _K_I, _K_D

    @cython.locals(theta=cython.double, psi=cython.double, u=cython.double, v=cython.double, w=cython.double,
                   q=cython.double, r=cython.double, cth=cython.double, phi=cython.double, cphi=cython.double,
                   sphi=cython.double, sth=cython.double, cpsi=cython.double, spsi=cython.double,
                   sec=cython.double)
    cpdef command(self, object eta, object nu, object eta_d, object eta_d_dot, object eta_d_ddot,
                  object state=*, object v_c=*)
