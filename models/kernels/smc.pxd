# C types for smc.py when it is compiled (Cython's augmenting declarations; the .py stays
# the source that runs without Cython). Scalars the source forms as floats are C doubles;
# what is returned or kept stays as the source builds it.
cimport cython

from .actuated cimport Frame, Memoryless
from .mapping cimport CommandMap


cdef class SMCKernel(Memoryless):
    cdef public object law
    cdef public Frame _frame
    cdef public CommandMap _map
    cdef public double _lam, _phi
    cdef public tuple _K_s, _K
    cdef public bint _rows

    @cython.locals(frame=Frame, cphi=cython.double, sphi=cython.double, cth=cython.double, sth=cython.double,
                   tth=cython.double, sec=cython.double, lam=cython.double, e0=cython.double, e1=cython.double,
                   e2=cython.double, ed0=cython.double, ed1=cython.double, ed2=cython.double, s0=cython.double,
                   s1=cython.double, s2=cython.double, rd0=cython.double, a0=cython.double, a1=cython.double,
                   a2=cython.double, G00=cython.double, G01=cython.double, G02=cython.double, G10=cython.double,
                   G11=cython.double, G12=cython.double, G20=cython.double, G21=cython.double, G22=cython.double,
                   phi=cython.double)
    cpdef command(self, object eta, object nu, object eta_d, object eta_d_dot, object eta_d_ddot,
                  object state=*, object v_c=*)
