/* C99 compile-time assertion: a negative array size fails to compile. */
#ifndef FLIGHT_ASSERT_H
#define FLIGHT_ASSERT_H

#define FLIGHT_STATIC_ASSERT(cond, name) typedef char flight_static_assert_##name[(cond) ? 1 : -1]

#endif
