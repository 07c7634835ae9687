# C types for mbc.py when it is compiled (Cython's augmenting declarations; the .py stays
# the source that runs without Cython). Scalars the source forms as floats are C doubles;
# what is returned or kept stays as the source builds it. A division whose divisor may be
# zero keeps an object operand (G's diagonal in BandwidthScale.alpha), so that it raises
# Python's ZeroDivisionError with Python's message.
cimport cython

from .actuated cimport Frame, Memoryless
from .mapping cimport CommandMap


cdef class BandwidthScale:
    cdef public CommandMap _map
    cdef public tuple _ends, _omega_n
    cdef public double _scale
    cdef public object _w_max

    @cython.locals(q=cython.double, scale=cython.double, i=cython.Py_ssize_t,
                   c0=cython.double, c1=cython.double, c2=cython.double, c3=cython.double, c4=cython.double,
                   c5=cython.double, h0=cython.double, h1=cython.double, h2=cython.double, h3=cython.double,
                   h4=cython.double, h5=cython.double, n0=cython.double, n1=cython.double, n2=cython.double,
                   n3=cython.double, n4=cython.double, n5=cython.double, k0=cython.double, k1=cython.double,
                   k2=cython.double, k3=cython.double, k4=cython.double, k5=cython.double,
                   P0=cython.double, P1=cython.double, P2=cython.double, P3=cython.double, P4=cython.double,
                   P5=cython.double, e_plus=cython.double, e_minus=cython.double, lo=cython.double,
                   hi=cython.double, di=cython.double, pi=cython.double, disc=cython.double, sq=cython.double,
                   root=cython.double, a=cython.double, w=cython.double)
    cpdef list alpha(self, object P, object G, object target, object d, object p, double u, bint relative)


cdef class MBCKernel(Memoryless):
    cdef public object law
    cdef public Frame _frame
    cdef public object _M_C, _M_RB, _M_A_C, _scaling
    cdef public tuple _K_P, _K_D
    cdef public bint _full, _rows, _desired
    cdef public CommandMap _map

    @cython.locals(frame=Frame, cphi=cython.double, sphi=cython.double, cth=cython.double, sth=cython.double,
                   tth=cython.double, sec=cython.double, d0=cython.double, d1=cython.double, d2=cython.double,
                   p0=cython.double, p1=cython.double, p2=cython.double, p=cython.double, q=cython.double,
                   r=cython.double, a0=cython.double, a1=cython.double, a2=cython.double, r00=cython.double,
                   r01=cython.double, r02=cython.double,
                   x0=cython.double, x1=cython.double, x2=cython.double, x3=cython.double, x4=cython.double,
                   x5=cython.double, y0=cython.double, y1=cython.double, y2=cython.double, y3=cython.double,
                   y4=cython.double, y5=cython.double, z0=cython.double, z1=cython.double, z2=cython.double,
                   z3=cython.double, z4=cython.double, z5=cython.double, k0=cython.double, k1=cython.double,
                   k2=cython.double, k3=cython.double, k4=cython.double, k5=cython.double, l0=cython.double,
                   l1=cython.double, l2=cython.double, l3=cython.double, l4=cython.double, l5=cython.double,
                   T21=cython.double, T22=cython.double, u=cython.double, v=cython.double, w=cython.double,
                   wv0=cython.double, wv1=cython.double, wv2=cython.double, n0=cython.double, n1=cython.double,
                   n2=cython.double, n3=cython.double, n4=cython.double, n5=cython.double,
                   G00=cython.double, G01=cython.double, G02=cython.double, G10=cython.double, G11=cython.double,
                   G12=cython.double, G20=cython.double, G21=cython.double, G22=cython.double,
                   f0=cython.double, f1=cython.double, f2=cython.double, relative=bint)
    cpdef command(self, object eta, object nu, object eta_d, object eta_d_dot, object eta_d_ddot,
                  object state=*, object v_c=*)

    @cython.locals(frame=Frame, p=cython.double, q=cython.double, r=cython.double, nc0=cython.double,
                   nc1=cython.double, nc2=cython.double, x0=cython.double, x1=cython.double, x2=cython.double)
    cpdef tuple _full_inverse_terms(self, object nu, object nu_r, bint current, object g)
