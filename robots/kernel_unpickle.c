/* numba_unpickle for the kernels' ahead-of-time build (robots/kernel_build.py): numba's own
 * (renamed numba_unpickle_uncached when the build compiles numba's C sources), memoised by the
 * address of the pickled constant as numba's JIT memoises it (numba.core.serialize). Without
 * it a pycc module unpickles the Python type of every array it returns, at every call. Called
 * with the GIL held. */
#undef numba_unpickle
#include <Python.h>

PyObject *numba_unpickle_uncached(const char *data, int n, const char *hashed);

#define MEMO_SIZE 512                 /* open addressing; a build has a few dozen constants */
static const char *memo_data[MEMO_SIZE];
static PyObject *memo_obj[MEMO_SIZE];

PyObject *
numba_unpickle(const char *data, int n, const char *hashed)
{
    size_t i = ((size_t)data >> 3) % MEMO_SIZE;
    for (size_t probe = 0; probe < MEMO_SIZE; probe++, i = (i + 1) % MEMO_SIZE) {
        if (memo_data[i] == data) {
            Py_INCREF(memo_obj[i]);
            return memo_obj[i];
        }
        if (memo_data[i] == NULL) {
            PyObject *obj = numba_unpickle_uncached(data, n, hashed);
            if (obj != NULL) {
                memo_data[i] = data;
                memo_obj[i] = obj;
                Py_INCREF(obj);       /* the memo's reference */
            }
            return obj;
        }
    }
    return numba_unpickle_uncached(data, n, hashed);
}
