/* The data rows of a clean motion CSV file in one pass: the compiled fast path of
 * motionref.io.table.read_table (loaded with ctypes; no Python API used).
 *
 * "Clean" means: every line holds the same number of cells, separated by ',' and ended by '\n' or
 * "\r\n" (the last line may lack it), and every cell is one plain decimal number,
 * [+-]?(digits[.digits*] | .digits)([eE][+-]?digits)? with an exponent of at most 290 in size,
 * and nothing else: no blanks, quotes, empty cells, inf or nan. Anything else returns failure
 * and the caller's general parsers take the file (they find and locate every problem).
 *
 * A subnormal value fails too (the C++ reader's std::stod refuses it). Values are correctly
 * rounded, as strtod gives them: a cell of at most 19 significant digits
 * whose integer fits in 53 bits and whose power of ten is at most 22 is one exact IEEE division
 * or multiplication of two exactly represented numbers (correctly rounded by definition); any
 * other cell goes to the C library's strtod. */

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static const double POWERS_OF_TEN[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

#define MAX_EXPONENT 290
#define MAX_CELL 256

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* Parse the number starting at text[start] (text[size] is never read). Returns the index of the
 * first byte after it, or -1 if no plain number starts there. */
static long parse_number(const char *text, long start, long size, double *out)
{
    long i = start;
    int negative = 0;
    if (i < size && (text[i] == '+' || text[i] == '-')) {
        negative = text[i] == '-';
        i++;
    }
    uint64_t mantissa = 0;
    int digits = 0;  /* significant digits in the mantissa (leading zeros not counted) */
    int dropped = 0; /* digits beyond 19: the value needs strtod */
    long scale = 0;  /* power of ten of the mantissa's last digit */
    const long first_digit = i;
    for (; i < size && is_digit(text[i]); i++) {
        if (digits < 19) {
            mantissa = mantissa * 10 + (uint64_t)(text[i] - '0');
            digits += mantissa != 0;
        } else {
            dropped = 1;
            scale++;
        }
    }
    long any = i - first_digit;
    if (i < size && text[i] == '.') {
        const long fraction = ++i;
        for (; i < size && is_digit(text[i]); i++) {
            if (digits < 19) {
                mantissa = mantissa * 10 + (uint64_t)(text[i] - '0');
                digits += mantissa != 0;
                scale--;
            } else {
                dropped = 1;
            }
        }
        any += i - fraction;
    }
    if (!any) return -1;
    if (i < size && (text[i] == 'e' || text[i] == 'E')) {
        i++;
        int exponent_negative = 0;
        if (i < size && (text[i] == '+' || text[i] == '-')) {
            exponent_negative = text[i] == '-';
            i++;
        }
        if (i >= size || !is_digit(text[i])) return -1;
        long exponent = 0;
        for (; i < size && is_digit(text[i]); i++) {
            exponent = exponent * 10 + (text[i] - '0');
            if (exponent > MAX_EXPONENT) return -1;
        }
        scale += exponent_negative ? -exponent : exponent;
    }
    /* far from 1 (a long run of zeros, or many digits): strtod may flush to zero or overflow,
     * which the C++ reader's std::stod refuses (ERANGE): the general parsers decide */
    if (mantissa != 0 && (scale + digits < -MAX_EXPONENT || scale + digits > MAX_EXPONENT)) return -1;
    if (!dropped && mantissa < ((uint64_t)1 << 53) && scale >= -22 && scale <= 22) {
        double value = (double)mantissa;
        value = scale < 0 ? value / POWERS_OF_TEN[-scale] : value * POWERS_OF_TEN[scale];
        *out = negative ? -value : value;
        return i;
    }
    if (i - start >= MAX_CELL) return -1;
    char cell[MAX_CELL];
    memcpy(cell, text + start, (size_t)(i - start));
    cell[i - start] = '\0';
    char *stop = NULL;
    const double value = strtod(cell, &stop);
    if (stop != cell + (i - start)) return -1; /* e.g. another locale's decimal point */
    if (value != 0.0 && fabs(value) < DBL_MIN) return -1; /* subnormal: std::stod's ERANGE */
    *out = value;
    return i;
}

/* Parse text[0, size) into out (capacity values, row-major). Returns 0 and sets *rows / *cols,
 * or -1 when the text is not clean (see above) or does not fit. */
int motionref_parse_rows(const char *text, long size, double *out, long capacity, long *rows, long *cols)
{
    long count = 0, row = 0, width = -1, in_row = 0, i = 0;
    while (i < size) {
        if (count >= capacity) return -1;
        i = parse_number(text, i, size, out + count);
        if (i < 0) return -1;
        count++;
        in_row++;
        if (i < size && text[i] == ',') {
            i++;
            continue;
        }
        if (i < size) { /* the line ends: "\n" or "\r\n" */
            if (text[i] == '\r') i++;
            if (i >= size || text[i] != '\n') return -1;
            i++;
        }
        if (width < 0) width = in_row;
        else if (in_row != width) return -1;
        row++;
        in_row = 0;
    }
    if (row == 0 || in_row != 0) return -1;
    *rows = row;
    *cols = width;
    return 0;
}

/* setuptools builds this file as an extension module; Python never imports it (ctypes loads it),
 * but Windows linkers want the module's init symbol to exist. */
void *PyInit__csv(void) { return 0; }
