// SymEngine's serialization -> hash-consed expression graph, compiled (eombench/graph/symengine_reader.py).
//
// The same reader as symengine_reader._parse_symengine, step for step: the same objects make the same nodes in
// the same order, so the graph is node for node the one the Python reader builds (the tests compare the two on
// every kind of node).  It needs no SymEngine header: it reads the bytes of cereal's portable binary archive as
// that docstring describes them.  Whatever it does not know (a big-endian archive, an unknown type code, a power
// with a non-numeric or floating exponent, a NaN constant, bytes that end early) makes it return an error, and
// the Python reader decides.
//
// Interface (ctypes): eombench_se_read(bytes, length, codes[11], symbol_flag, constant names "pi\0E\0", their
// doubles, their count) -> handle or null; eombench_se_sizes(handle, sizes[4]) gives nodes, arguments, text
// bytes, outputs; eombench_se_copy(handle, ...) fills the caller's arrays; eombench_se_free(handle).

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

namespace {

enum Op : int8_t { SYM = 0, CONST = 1, ADD = 2, MUL = 3, POW = 4, SIN = 5, COS = 6, SIGN = 7 };
enum ValueKind : int8_t { NONE = 0, SYMBOL = 1, INTEGER = 2, FRACTION = 3, REAL = 4 };

struct Unparsed {};

struct Value {                       // a node's value: a symbol's name, a constant, a power's exponent
    int8_t kind = NONE;
    std::string text;                // SYMBOL: the name; INTEGER: decimal; FRACTION: "p/q"
    double real = 0.0;
    bool is_integer(const char *t) const { return kind == INTEGER && text == t; }
    bool is_zero() const { return (kind == INTEGER && text == "0") || (kind == REAL && real == 0.0); }
};

struct Builder {                     // GraphBuilder.node, with the same keys
    std::vector<int8_t> op;
    std::vector<int64_t> offsets{0};
    std::vector<int32_t> args;
    std::vector<Value> values;
    std::unordered_map<std::string, int32_t> index;
    std::string key;
    Builder() { index.reserve(1 << 16); }

    int32_t node(int8_t o, std::vector<int32_t> a, const Value &v) {
        if (o == ADD || o == MUL) {
            std::sort(a.begin(), a.end());
            if (a.size() == 1) return a[0];
        }
        key.assign(1, static_cast<char>(o));
        key.append(reinterpret_cast<const char *>(a.data()), a.size() * sizeof(int32_t));
        key.push_back('|');
        key.push_back(static_cast<char>(v.kind));
        if (v.kind == REAL) {       // Python's float keys: -0.0 == 0.0
            double r = v.real == 0.0 ? 0.0 : v.real;
            key.append(reinterpret_cast<const char *>(&r), sizeof r);
        } else {
            key.append(v.text);
        }
        auto found = index.find(key);
        if (found != index.end()) return found->second;
        int32_t id = static_cast<int32_t>(op.size());
        op.push_back(o);
        args.insert(args.end(), a.begin(), a.end());
        offsets.push_back(static_cast<int64_t>(args.size()));
        values.push_back(v);
        index.emplace(key, id);
        return id;
    }
};

// a descriptor (the Python reader's tuples): 'n' a number, 'x' a node made when read, 'm' a product made when
// first used, 'f' the container; small, as there is one for every object of the bytes
struct Desc {
    char kind;
    bool integer;                    // 'n': an Integer (not a Rational, double or constant)
    int32_t id;                      // 'x', and 'm' once made; 'n': its number in Reader::numbers
    int64_t start, count;            // 'm': its coefficient and (base, exponent) pairs, 'f': its arguments, in
                                     // Reader::lists
};

struct Frame {
    uint8_t code;
    uint64_t addr;
    size_t kids;                     // where its arguments begin on Reader::pending
    uint64_t need;
    bool pairs_pending;
};

struct Reader {
    const uint8_t *data;
    int64_t len;
    int64_t pos = 5;
    uint8_t c_int, c_rat, c_real, c_sym, c_add, c_mul, c_pow, c_sin, c_cos, c_const, c_container, c_sign;
    bool symbol_flag;
    std::unordered_map<std::string, double> constants;
    std::vector<Desc> descs;
    std::vector<Value> numbers;
    std::vector<int64_t> lists, pending;
    Builder b;
    std::vector<int32_t> outputs;
    const Value none;

    uint64_t u64(int64_t at) const {
        if (at < 0 || at + 8 > len) throw Unparsed();
        uint64_t v;
        std::memcpy(&v, data + at, 8);   // the archive is little-endian (checked), as is this machine
        return v;
    }
    uint8_t byte(int64_t at) const {
        if (at < 0 || at >= len) throw Unparsed();
        return data[at];
    }
    std::string string() {
        uint64_t n = u64(pos);
        pos += 8;
        if (n > static_cast<uint64_t>(len - pos)) throw Unparsed();
        std::string s(reinterpret_cast<const char *>(data + pos), n);
        pos += static_cast<int64_t>(n);
        return s;
    }
    int64_t add(const Desc &d) {
        descs.push_back(d);
        return static_cast<int64_t>(descs.size()) - 1;
    }
    int64_t number(Value v, bool integer) {
        numbers.push_back(std::move(v));
        return add(Desc{'n', integer, static_cast<int32_t>(numbers.size() - 1), 0, 0});
    }
    int64_t made(int32_t id) { return add(Desc{'x', false, id, 0, 0}); }
    const Value &value_of(int64_t k) const { return numbers[descs[k].id]; }
    bool is_one(int64_t k) const { return descs[k].kind == 'n' && descs[k].integer && value_of(k).is_integer("1"); }

    int32_t node_of(int64_t k) {
        const Desc d = descs[k];
        if (d.kind == 'x') return d.id;
        if (d.kind == 'n') return b.node(CONST, {}, numbers[d.id]);
        if (d.kind == 'm') {
            if (d.id < 0) {
                std::vector<int32_t> a;
                int64_t coef = lists[d.start];
                if (!is_one(coef)) a.push_back(node_of(coef));
                for (int64_t j = 0; j < d.count; ++j) a.push_back(factor(lists[d.start + 1 + 2 * j],
                                                                       lists[d.start + 2 + 2 * j]));
                descs[k].id = b.node(MUL, std::move(a), none);
            }
            return descs[k].id;
        }
        throw Unparsed();
    }
    int32_t power(int64_t base, int64_t e) {
        if (descs[e].kind != 'n' || value_of(e).kind == REAL) throw Unparsed();   // floats: Python decides
        node_of(e);                                   // the walk visits the exponent
        int32_t bid = node_of(base);
        return b.node(POW, {bid}, value_of(e));
    }
    int32_t factor(int64_t base, int64_t e) { return is_one(e) ? node_of(base) : power(base, e); }

    int64_t finish(uint8_t code, size_t first, size_t n) {
        const int64_t *kids = pending.data() + first;
        if (code == c_add) {
            if (n == 0 || descs[kids[0]].kind != 'n') throw Unparsed();
            std::vector<int32_t> a;
            if (!value_of(kids[0]).is_zero()) a.push_back(node_of(kids[0]));
            for (size_t j = 1; j + 1 < n; j += 2) {
                int64_t t = kids[j], k = kids[j + 1];
                if (descs[k].kind != 'n') throw Unparsed();
                if (is_one(k)) {
                    a.push_back(node_of(t));
                } else {
                    std::vector<int32_t> m{0};
                    const Desc dt = descs[t];
                    if (dt.kind == 'm') {
                        for (int64_t i = 0; i < dt.count; ++i) m.push_back(factor(lists[dt.start + 1 + 2 * i],
                                                                                  lists[dt.start + 2 + 2 * i]));
                    } else {
                        m.push_back(node_of(t));
                    }
                    m[0] = node_of(k);                // after the factors, as the Python reader makes it
                    a.push_back(b.node(MUL, std::move(m), none));
                }
            }
            return made(b.node(ADD, std::move(a), none));
        }
        if (code == c_mul) {
            if (n == 0 || descs[kids[0]].kind != 'n') throw Unparsed();
            int64_t start = static_cast<int64_t>(lists.size());
            lists.insert(lists.end(), kids, kids + n - (n - 1) % 2);
            return add(Desc{'m', false, -1, start, static_cast<int64_t>((n - 1) / 2)});
        }
        if (code == c_pow) return made(power(kids[0], kids[1]));
        if (code == c_sin || code == c_cos || code == c_sign)
            return made(b.node(code == c_sin ? SIN : code == c_cos ? COS : SIGN, {node_of(kids[0])}, none));
        if (code == c_rat) {
            const Desc &p = descs[kids[0]], &q = descs[kids[1]];
            if (p.kind != 'n' || q.kind != 'n' || !(p.integer && q.integer)) throw Unparsed();
            Value v;
            v.kind = FRACTION;
            v.text = numbers[p.id].text + "/" + numbers[q.id].text;
            return number(std::move(v), false);
        }
        int64_t start = static_cast<int64_t>(lists.size());
        lists.insert(lists.end(), kids, kids + n);
        return add(Desc{'f', false, -1, start, static_cast<int64_t>(n)});
    }

    void read() {
        if (len < 5 || data[0] != 1) throw Unparsed();
        std::unordered_map<uint64_t, int64_t> seen;
        seen.reserve(static_cast<size_t>(len / 24));
        descs.reserve(static_cast<size_t>(len / 24));
        std::vector<Frame> stack;
        while (true) {
            uint64_t addr = u64(pos);
            uint8_t first = byte(pos + 8);
            pos += 9;
            int64_t d;
            if (!first) {
                auto found = seen.find(addr);
                if (found == seen.end()) throw Unparsed();
                d = found->second;
            } else {
                uint8_t code = byte(pos);
                pos += 1;
                bool framed = false;
                Frame frame{code, addr, pending.size(), 0, false};
                if (code == c_sym) {
                    uint8_t python_subclass = 0;
                    if (symbol_flag) python_subclass = byte(pos++);
                    Value v;
                    v.kind = SYMBOL;
                    v.text = string();
                    if (symbol_flag && python_subclass) {
                        string();
                        pos += 1;
                    }
                    d = made(b.node(SYM, {}, v));
                } else if (code == c_int) {
                    Value v;
                    v.kind = INTEGER;
                    v.text = string();
                    if (v.text.empty()) throw Unparsed();
                    d = number(std::move(v), true);
                } else if (code == c_real) {
                    Value v;
                    v.kind = REAL;
                    if (pos + 8 > len) throw Unparsed();
                    std::memcpy(&v.real, data + pos, 8);
                    pos += 8;
                    if (v.real != v.real) throw Unparsed();          // NaN: Python's keys differ
                    d = number(std::move(v), false);
                } else if (code == c_const) {
                    auto found = constants.find(string());
                    if (found == constants.end()) throw Unparsed();
                    Value v;
                    v.kind = REAL;
                    v.real = found->second;
                    d = number(std::move(v), false);
                } else if (code == c_add || code == c_mul) {
                    frame.need = 1, frame.pairs_pending = true, framed = true;
                } else if (code == c_pow || code == c_rat) {
                    frame.need = 2, framed = true;
                } else if (code == c_sin || code == c_cos || code == c_sign) {
                    frame.need = 1, framed = true;
                } else if (code == c_container && stack.empty() && pos == 15) {
                    string();
                    frame.need = u64(pos);
                    pos += 8;
                    framed = true;
                } else {
                    throw Unparsed();
                }
                if (framed) {
                    if (frame.need) {
                        stack.push_back(frame);
                        continue;
                    }
                    d = finish(code, pending.size(), 0);
                }
                seen[addr] = d;
            }
            while (true) {                           // hand d to its parent; finish the complete ones
                if (stack.empty()) {
                    if (descs[d].kind != 'f' || pos != len) throw Unparsed();
                    Desc f = descs[d];
                    for (int64_t j = 0; j < f.count; ++j) outputs.push_back(node_of(lists[f.start + j]));
                    return;
                }
                Frame &top = stack.back();
                pending.push_back(d);
                if (top.pairs_pending) {
                    top.pairs_pending = false;
                    top.need += 2 * u64(pos);
                    pos += 8;
                }
                if (pending.size() - top.kids < top.need) break;
                Frame done = top;
                stack.pop_back();
                d = finish(done.code, done.kids, pending.size() - done.kids);
                pending.resize(done.kids);
                seen[done.addr] = d;
            }
        }
    }
};

}  // namespace

extern "C" {

void *eombench_se_read(const uint8_t *data, int64_t len, const int64_t *codes, int symbol_flag,
                       const char *constant_names, const double *constant_values, int n_constants) {
    auto *r = new Reader();
    r->data = data;
    r->len = len;
    uint8_t *c[] = {&r->c_int, &r->c_rat, &r->c_real, &r->c_sym, &r->c_add, &r->c_mul,
                    &r->c_pow, &r->c_sin, &r->c_cos, &r->c_const, &r->c_container, &r->c_sign};
    for (int k = 0; k < 12; ++k) *c[k] = static_cast<uint8_t>(codes[k]);
    r->symbol_flag = symbol_flag != 0;
    const char *name = constant_names;
    for (int k = 0; k < n_constants; ++k) {
        r->constants[name] = constant_values[k];
        name += std::strlen(name) + 1;
    }
    try {
        r->read();
    } catch (...) {                     // Unparsed, or out of memory: the Python reader decides
        delete r;
        return nullptr;
    }
    return r;
}

void eombench_se_sizes(void *handle, int64_t *sizes) {
    auto *r = static_cast<Reader *>(handle);
    int64_t text = 0;
    for (auto &v : r->b.values) text += static_cast<int64_t>(v.text.size());
    sizes[0] = static_cast<int64_t>(r->b.op.size());
    sizes[1] = static_cast<int64_t>(r->b.args.size());
    sizes[2] = text;
    sizes[3] = static_cast<int64_t>(r->outputs.size());
}

// op[n], offsets[n + 1], args[arguments], kind[n], text_end[n] (end of each node's text in text[]), text[], real[n],
// outputs[]
void eombench_se_copy(void *handle, int8_t *op, int64_t *offsets, int32_t *args, int8_t *kind, int64_t *text_end,
                      char *text, double *real, int32_t *outputs) {
    auto *r = static_cast<Reader *>(handle);
    size_t n = r->b.op.size();
    std::memcpy(op, r->b.op.data(), n);
    std::memcpy(offsets, r->b.offsets.data(), (n + 1) * sizeof(int64_t));
    std::memcpy(args, r->b.args.data(), r->b.args.size() * sizeof(int32_t));
    int64_t at = 0;
    for (size_t k = 0; k < n; ++k) {
        const Value &v = r->b.values[k];
        kind[k] = v.kind;
        std::memcpy(text + at, v.text.data(), v.text.size());
        at += static_cast<int64_t>(v.text.size());
        text_end[k] = at;
        real[k] = v.real;
    }
    std::memcpy(outputs, r->outputs.data(), r->outputs.size() * sizeof(int32_t));
}

void eombench_se_free(void *handle) { delete static_cast<Reader *>(handle); }

}
