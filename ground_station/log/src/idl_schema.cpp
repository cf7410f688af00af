#include "flowindi/ground_station/idl_schema.h"

#include <cctype>
#include <charconv>
#include <cstring>
#include <stdexcept>

namespace flowindi::ground_station {
namespace {

// ---- tokens -------------------------------------------------------------------------------

struct Token {
  std::string text;
  int line = 0;
};

std::vector<Token> Tokenize(std::string_view text, std::string_view file) {
  std::vector<Token> tokens;
  int line = 1;
  std::size_t i = 0;
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument(std::string(file) + ":" + std::to_string(line) + ": " + why);
  };
  while (i < text.size()) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      ++i;
    } else if (std::isspace(static_cast<unsigned char>(c)) != 0) {
      ++i;
    } else if (text.substr(i, 2) == "//") {
      while (i < text.size() && text[i] != '\n') ++i;
    } else if (text.substr(i, 2) == "/*") {
      const std::size_t end = text.find("*/", i + 2);
      if (end == std::string_view::npos) fail("unterminated comment");
      for (std::size_t k = i; k < end; ++k) line += text[k] == '\n' ? 1 : 0;
      i = end + 2;
    } else if (c == '#') {  // preprocessor lines (#include guards) carry no type information
      while (i < text.size() && text[i] != '\n') ++i;
    } else if (std::isalpha(static_cast<unsigned char>(c)) != 0 || c == '_' || c == ':') {
      std::size_t j = i;
      while (j < text.size() && (std::isalnum(static_cast<unsigned char>(text[j])) != 0 ||
                                 text[j] == '_' || text[j] == ':')) {
        ++j;
      }
      tokens.push_back({std::string(text.substr(i, j - i)), line});
      i = j;
    } else if (std::isdigit(static_cast<unsigned char>(c)) != 0) {
      std::size_t j = i;
      while (j < text.size() &&
             (std::isalnum(static_cast<unsigned char>(text[j])) != 0 || text[j] == '.')) {
        ++j;
      }
      tokens.push_back({std::string(text.substr(i, j - i)), line});
      i = j;
    } else if (std::strchr("{}[]<>;,=()*+-", c) != nullptr) {
      tokens.push_back({std::string(1, c), line});
      ++i;
    } else if (c == '"' || c == '\'') {
      std::size_t j = i + 1;
      while (j < text.size() && text[j] != c) ++j;
      tokens.push_back({std::string(text.substr(i, j + 1 - i)), line});
      i = j + 1;
    } else {
      fail(std::string("unexpected character '") + c + "'");
    }
  }
  return tokens;
}

struct Primitive {
  std::string_view words;
  PrimitiveKind kind;
};
constexpr Primitive kPrimitives[] = {
    {"unsigned long long", PrimitiveKind::kUint64},
    {"long long", PrimitiveKind::kInt64},
    {"unsigned long", PrimitiveKind::kUint32},
    {"unsigned short", PrimitiveKind::kUint16},
    {"long double", PrimitiveKind::kDouble},
    {"boolean", PrimitiveKind::kBool},
    {"char", PrimitiveKind::kChar},
    {"octet", PrimitiveKind::kUint8},
    {"int8", PrimitiveKind::kInt8},
    {"uint8", PrimitiveKind::kUint8},
    {"int16", PrimitiveKind::kInt16},
    {"uint16", PrimitiveKind::kUint16},
    {"short", PrimitiveKind::kInt16},
    {"int32", PrimitiveKind::kInt32},
    {"uint32", PrimitiveKind::kUint32},
    {"long", PrimitiveKind::kInt32},
    {"int64", PrimitiveKind::kInt64},
    {"uint64", PrimitiveKind::kUint64},
    {"float", PrimitiveKind::kFloat},
    {"double", PrimitiveKind::kDouble},
    {"string", PrimitiveKind::kString},
};

}  // namespace

// ---- parser -------------------------------------------------------------------------------

namespace {

// The most elements an array (the product of its sizes) or a bounded sequence may declare.
constexpr std::int64_t kMaxElements = std::int64_t{1} << 30;

class Parser {
 public:
  Parser(std::vector<Token> tokens, std::string_view file,
         std::vector<std::unique_ptr<StructSchema>>* structs,
         std::map<std::string, std::int64_t, std::less<>>* constants)
      : tokens_(std::move(tokens)), file_(file), structs_(structs), constants_(constants) {}

  void Run() {
    while (!AtEnd()) Definition();
  }

 private:
  [[noreturn]] void Fail(const std::string& why) const {
    const int line = pos_ < tokens_.size() ? tokens_[pos_].line
                     : tokens_.empty()     ? 1
                                           : tokens_.back().line;
    throw std::invalid_argument(file_ + ":" + std::to_string(line) + ": " + why);
  }
  bool AtEnd() const { return pos_ >= tokens_.size(); }
  const std::string& Peek(std::size_t ahead = 0) const {
    static const std::string kEnd;
    return pos_ + ahead < tokens_.size() ? tokens_[pos_ + ahead].text : kEnd;
  }
  std::string Take() {
    if (AtEnd()) Fail("unexpected end of IDL");
    return tokens_[pos_++].text;
  }
  void Expect(std::string_view text) {
    if (Peek() != text) Fail("expected '" + std::string(text) + "', found '" + Peek() + "'");
    ++pos_;
  }
  bool Accept(std::string_view text) {
    if (Peek() != text) return false;
    ++pos_;
    return true;
  }
  std::string Scoped(const std::string& name) const {
    std::string out;
    for (const std::string& m : modules_) out += m + "::";
    return out + name;
  }

  void Definition() {
    if (Accept(";")) return;
    if (Accept("module")) {
      modules_.push_back(Take());
      Expect("{");
      while (!Accept("}")) {
        if (AtEnd()) Fail("module '" + modules_.back() + "' is not closed");
        Definition();
      }
      Accept(";");
      modules_.pop_back();
    } else if (Accept("const")) {
      Const();
    } else if (Accept("struct")) {
      Struct();
    } else {
      Fail("unsupported IDL construct '" + Peek() + "'");
    }
  }

  void Const() {
    FieldSchema type;
    TypeSpec(&type);
    const std::string name = Take();
    Expect("=");
    if (type.kind == PrimitiveKind::kFloat || type.kind == PrimitiveKind::kDouble ||
        type.kind == PrimitiveKind::kString || type.kind == PrimitiveKind::kChar) {
      while (!AtEnd() && Peek() != ";") ++pos_;  // not needed for array sizes
    } else if (type.kind == PrimitiveKind::kBool) {
      const std::string value = Take();
      (*constants_)[Scoped(name)] = value == "TRUE" || value == "true" ? 1 : 0;
    } else {
      (*constants_)[Scoped(name)] = Expression();
    }
    Expect(";");
  }

  // Integer constant expressions: + - * and parentheses, in 64 bits. A result that does not fit
  // is an error of the IDL text, not a wrapped value.
  std::int64_t Expression() {
    std::int64_t value = Term();
    while (Peek() == "+" || Peek() == "-") {
      const bool plus = Take() == "+";
      const std::int64_t rhs = Term();
      const bool overflow = plus ? __builtin_add_overflow(value, rhs, &value)
                                 : __builtin_sub_overflow(value, rhs, &value);
      if (overflow) Fail("integer expression overflows 64 bits");
    }
    return value;
  }
  std::int64_t Term() {
    std::int64_t value = Factor();
    while (Accept("*")) {
      if (__builtin_mul_overflow(value, Factor(), &value)) {
        Fail("integer expression overflows 64 bits");
      }
    }
    return value;
  }
  std::int64_t Factor() {
    if (Accept("(")) {
      const std::int64_t value = Expression();
      Expect(")");
      return value;
    }
    if (Accept("-")) {
      std::int64_t value = 0;
      if (__builtin_sub_overflow(std::int64_t{0}, Factor(), &value)) {
        Fail("integer expression overflows 64 bits");
      }
      return value;
    }
    const std::string token = Take();
    if (std::isdigit(static_cast<unsigned char>(token[0])) != 0) {
      std::int64_t value = 0;
      const bool hex = token.size() > 2 && (token[1] == 'x' || token[1] == 'X');
      const char* begin = token.data() + (hex ? 2 : 0);
      const char* end = token.data() + token.size();
      const auto result = std::from_chars(begin, end, value, hex ? 16 : 10);
      if (result.ec != std::errc() || result.ptr != end) Fail("bad integer '" + token + "'");
      return value;
    }
    // A constant, by its name in the current scope or any enclosing one.
    for (std::size_t depth = modules_.size() + 1; depth-- > 0;) {
      std::string scoped;
      for (std::size_t k = 0; k < depth; ++k) scoped += modules_[k] + "::";
      const auto it = constants_->find(scoped + token);
      if (it != constants_->end()) return it->second;
    }
    Fail("unknown constant '" + token + "'");
  }

  // Reads a type specification into `field` (kind, nested, sequence).
  void TypeSpec(FieldSchema* field) {
    if (Accept("sequence")) {
      Expect("<");
      FieldSchema element;
      TypeSpec(&element);
      if (element.is_sequence) Fail("sequences of sequences are not supported");
      field->kind = element.kind;
      field->nested = element.nested;
      field->is_sequence = true;
      if (Accept(",")) {
        const std::int64_t bound = Expression();
        if (bound <= 0 || bound > kMaxElements) Fail("bad sequence bound");
        field->sequence_bound = static_cast<std::uint32_t>(bound);
      }
      Expect(">");
      return;
    }
    for (const Primitive& primitive : kPrimitives) {
      std::size_t words = 0;
      std::size_t start = 0;
      bool match = true;
      while (start < primitive.words.size()) {
        std::size_t end = primitive.words.find(' ', start);
        if (end == std::string_view::npos) end = primitive.words.size();
        if (Peek(words) != primitive.words.substr(start, end - start)) {
          match = false;
          break;
        }
        ++words;
        start = end + 1;
      }
      if (match) {
        pos_ += words;
        field->kind = primitive.kind;
        if (field->kind == PrimitiveKind::kString && Accept("<")) {
          Expression();
          Expect(">");
        }
        return;
      }
    }
    const std::string name = Take();
    for (std::size_t depth = modules_.size() + 1; depth-- > 0;) {
      std::string scoped;
      for (std::size_t k = 0; k < depth; ++k) scoped += modules_[k] + "::";
      for (const auto& s : *structs_) {
        if (s->scoped_name == scoped + name || s->scoped_name == name) {
          field->kind = PrimitiveKind::kStruct;
          field->nested = s.get();
          return;
        }
      }
    }
    Fail("unknown type '" + name + "'");
  }

  void Struct() {
    auto schema = std::make_unique<StructSchema>();
    schema->scoped_name = Scoped(Take());
    Expect("{");
    while (!Accept("}")) {
      if (AtEnd()) Fail("struct '" + schema->scoped_name + "' is not closed");
      FieldSchema type;
      TypeSpec(&type);
      do {
        FieldSchema field = type;
        field.name = Take();
        while (Accept("[")) {
          const std::int64_t dim = Expression();
          if (dim <= 0 || dim > kMaxElements) Fail("bad array size of '" + field.name + "'");
          field.dims.push_back(static_cast<std::uint32_t>(dim));
          if (field.element_count() > kMaxElements) {
            Fail("array '" + field.name + "' has more than 2^30 elements");
          }
          Expect("]");
        }
        schema->fields.push_back(std::move(field));
      } while (Accept(","));
      Expect(";");
    }
    Accept(";");
    structs_->push_back(std::move(schema));
  }

  std::vector<Token> tokens_;
  std::string file_;
  std::vector<std::unique_ptr<StructSchema>>* structs_;
  std::map<std::string, std::int64_t, std::less<>>* constants_;
  std::vector<std::string> modules_;
  std::size_t pos_ = 0;
};

}  // namespace

std::uint64_t FieldSchema::element_count() const {
  std::uint64_t n = 1;
  for (std::uint32_t d : dims) n *= d;
  return n;
}

void IdlSchema::Parse(std::string_view idl_text, std::string_view file_label) {
  Parser(Tokenize(idl_text, file_label), file_label, &structs_, &constants_).Run();
}

std::string ScopedNameOfWireType(std::string_view wire_name) {
  std::string name(wire_name);
  const std::size_t dds = name.rfind("::dds_::");
  if (dds != std::string::npos && !name.empty() && name.back() == '_') {
    name = name.substr(0, dds) + "::" + name.substr(dds + 8, name.size() - dds - 9);
  }
  return name;
}

const StructSchema* IdlSchema::Find(std::string_view name) const {
  const std::string scoped = ScopedNameOfWireType(name);
  for (const auto& s : structs_) {
    if (s->scoped_name == scoped) return s.get();
  }
  return nullptr;
}

std::optional<std::int64_t> IdlSchema::Constant(std::string_view scoped_name) const {
  const auto it = constants_.find(scoped_name);
  if (it == constants_.end()) return std::nullopt;
  return it->second;
}

// ---- CDR decoding -------------------------------------------------------------------------

namespace {

std::size_t SizeOf(PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::kBool:
    case PrimitiveKind::kChar:
    case PrimitiveKind::kInt8:
    case PrimitiveKind::kUint8: return 1;
    case PrimitiveKind::kInt16:
    case PrimitiveKind::kUint16: return 2;
    case PrimitiveKind::kInt32:
    case PrimitiveKind::kUint32:
    case PrimitiveKind::kFloat: return 4;
    case PrimitiveKind::kInt64:
    case PrimitiveKind::kUint64:
    case PrimitiveKind::kDouble: return 8;
    case PrimitiveKind::kString: return 4;
    case PrimitiveKind::kStruct: return 1;
  }
  return 1;
}

struct OutOfData {};

class CdrCursor {
 public:
  CdrCursor(std::span<const std::uint8_t> body, bool little_endian)
      : body_(body), little_endian_(little_endian) {}

  void Align(std::size_t n) { pos_ = (pos_ + n - 1) / n * n; }
  template <class T>
  T Read() {
    Align(sizeof(T));
    if (pos_ + sizeof(T) > body_.size()) throw OutOfData{};
    unsigned char bytes[sizeof(T)];
    for (std::size_t i = 0; i < sizeof(T); ++i) {
      bytes[i] = little_endian_ ? body_[pos_ + i] : body_[pos_ + sizeof(T) - 1 - i];
    }
    pos_ += sizeof(T);
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }
  void Skip(std::size_t n, std::size_t align) {
    Align(align);
    if (pos_ + n > body_.size()) throw OutOfData{};
    pos_ += n;
  }
  std::size_t pos() const { return pos_; }
  std::string_view Bytes(std::size_t n) {
    if (pos_ + n > body_.size()) throw OutOfData{};
    std::string_view out(reinterpret_cast<const char*>(body_.data() + pos_), n);
    pos_ += n;
    return out;
  }

 private:
  std::span<const std::uint8_t> body_;
  bool little_endian_;
  std::size_t pos_ = 0;
};

template <class T>
std::string Number(T value) {
  char buffer[40];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

std::string ReadScalar(CdrCursor* cursor, PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::kBool: return cursor->Read<std::uint8_t>() != 0 ? "1" : "0";
    case PrimitiveKind::kChar: {
      const char c = static_cast<char>(cursor->Read<std::uint8_t>());
      return c == '\0' ? std::string() : std::string(1, c);
    }
    case PrimitiveKind::kInt8: return Number(static_cast<int>(cursor->Read<std::int8_t>()));
    case PrimitiveKind::kUint8: return Number(static_cast<unsigned>(cursor->Read<std::uint8_t>()));
    case PrimitiveKind::kInt16: return Number(cursor->Read<std::int16_t>());
    case PrimitiveKind::kUint16: return Number(cursor->Read<std::uint16_t>());
    case PrimitiveKind::kInt32: return Number(cursor->Read<std::int32_t>());
    case PrimitiveKind::kUint32: return Number(cursor->Read<std::uint32_t>());
    case PrimitiveKind::kInt64: return Number(cursor->Read<std::int64_t>());
    case PrimitiveKind::kUint64: return Number(cursor->Read<std::uint64_t>());
    case PrimitiveKind::kFloat: return Number(cursor->Read<float>());
    case PrimitiveKind::kDouble: return Number(cursor->Read<double>());
    case PrimitiveKind::kString: {
      const std::uint32_t length = cursor->Read<std::uint32_t>();  // includes the NUL
      std::string_view text = cursor->Bytes(length);
      const std::size_t nul = text.find('\0');
      return std::string(nul == std::string_view::npos ? text : text.substr(0, nul));
    }
    case PrimitiveKind::kStruct: break;
  }
  return {};
}

void WalkStruct(const StructSchema& schema, CdrCursor* cursor, std::uint64_t max_array,
                std::vector<std::string>* cells);

// One element of a field's type (a scalar or a nested struct), appended as cells.
void WalkElement(const FieldSchema& field, CdrCursor* cursor, std::uint64_t max_array,
                 std::vector<std::string>* cells) {
  if (field.kind == PrimitiveKind::kStruct) {
    WalkStruct(*field.nested, cursor, max_array, cells);
  } else {
    cells->push_back(ReadScalar(cursor, field.kind));
  }
}

void WalkField(const FieldSchema& field, CdrCursor* cursor, std::uint64_t max_array,
               std::vector<std::string>* cells) {
  if (field.is_sequence) {
    const std::uint32_t count = cursor->Read<std::uint32_t>();
    std::string joined;
    for (std::uint32_t i = 0; i < count; ++i) {
      std::vector<std::string> element;
      WalkElement(field, cursor, max_array, &element);
      for (const std::string& cell : element) {
        if (!joined.empty()) joined += ' ';
        joined += cell;
      }
    }
    cells->push_back(joined);
    return;
  }
  const std::uint64_t count = field.element_count();
  if (field.dims.empty()) {
    WalkElement(field, cursor, max_array, cells);
  } else if (field.kind == PrimitiveKind::kChar) {
    std::string_view text = cursor->Bytes(count);
    const std::size_t nul = text.find('\0');
    cells->push_back(std::string(nul == std::string_view::npos ? text : text.substr(0, nul)));
  } else if (count > max_array && field.kind != PrimitiveKind::kStruct &&
             field.kind != PrimitiveKind::kString) {
    cursor->Skip(count * SizeOf(field.kind), SizeOf(field.kind));
  } else {
    std::vector<std::string> ignored;
    for (std::uint64_t i = 0; i < count; ++i) {
      WalkElement(field, cursor, max_array, count > max_array ? &ignored : cells);
    }
  }
}

void WalkStruct(const StructSchema& schema, CdrCursor* cursor, std::uint64_t max_array,
                std::vector<std::string>* cells) {
  for (const FieldSchema& field : schema.fields) WalkField(field, cursor, max_array, cells);
}

std::string IndexSuffix(const std::vector<std::uint32_t>& dims, std::uint64_t flat) {
  std::string suffix;
  std::vector<std::uint64_t> index(dims.size());
  for (std::size_t d = dims.size(); d-- > 0;) {
    index[d] = flat % dims[d];
    flat /= dims[d];
  }
  for (std::uint64_t i : index) suffix += "_" + std::to_string(i);
  return suffix;
}

// Checks the encapsulation header; the body's endianness on success.
bool CheckEncapsulation(std::span<const std::uint8_t> payload, bool* little_endian,
                        std::string* error) {
  if (payload.size() < 4) {
    *error = "payload of " + std::to_string(payload.size()) + " bytes has no CDR header";
    return false;
  }
  // Encapsulation identifier (big-endian uint16): 0x0000 CDR_BE, 0x0001 CDR_LE.
  if (payload[0] != 0 || payload[1] > 1) {
    *error = "unsupported CDR encapsulation 0x" + Number(static_cast<unsigned>(payload[0])) +
             Number(static_cast<unsigned>(payload[1]));
    return false;
  }
  *little_endian = payload[1] == 1;
  return true;
}

}  // namespace

CdrTableDecoder::CdrTableDecoder(const StructSchema& schema, std::uint64_t max_array_elements)
    : schema_(schema), max_array_elements_(max_array_elements) {
  AddColumns(schema_, "");
}

void CdrTableDecoder::AddColumns(const StructSchema& schema, const std::string& prefix) {
  for (const FieldSchema& field : schema.fields) {
    const std::string name = prefix + field.name;
    const std::uint64_t count = field.element_count();
    if (field.is_sequence || field.dims.empty() || field.kind == PrimitiveKind::kChar) {
      if (field.kind == PrimitiveKind::kStruct && !field.is_sequence) {
        AddColumns(*field.nested, name + ".");
      } else {
        columns_.push_back(name);
      }
    } else if (count > max_array_elements_) {
      omitted_.push_back(name + "[" + std::to_string(count) + "]");
    } else {
      for (std::uint64_t i = 0; i < count; ++i) {
        const std::string element = name + IndexSuffix(field.dims, i);
        if (field.kind == PrimitiveKind::kStruct) {
          AddColumns(*field.nested, element + ".");
        } else {
          columns_.push_back(element);
        }
      }
    }
  }
}

bool CdrTableDecoder::Decode(std::span<const std::uint8_t> payload, std::vector<std::string>* cells,
                             std::string* error) const {
  cells->clear();
  bool little_endian = true;
  if (!CheckEncapsulation(payload, &little_endian, error)) return false;
  CdrCursor cursor(payload.subspan(4), little_endian);
  try {
    WalkStruct(schema_, &cursor, max_array_elements_, cells);
  } catch (const OutOfData&) {
    *error = "payload of " + std::to_string(payload.size()) + " bytes is too short for " +
             schema_.scoped_name;
    cells->clear();
    return false;
  }
  return true;
}

bool CdrFields::Parse(const StructSchema& schema, std::span<const std::uint8_t> payload,
                      std::string* error) {
  fields_.clear();
  if (!CheckEncapsulation(payload, &little_endian_, error)) return false;
  body_ = payload.subspan(4);
  CdrCursor cursor(body_, little_endian_);
  std::vector<std::string> ignored;
  try {
    for (const FieldSchema& field : schema.fields) {
      Located at;
      at.field = &field;
      const std::size_t element = SizeOf(field.kind);
      if (field.kind == PrimitiveKind::kStruct) {
        WalkField(field, &cursor, 0, &ignored);
        ignored.clear();
      } else if (field.kind == PrimitiveKind::kString && !field.is_sequence && field.dims.empty()) {
        const std::uint32_t length = cursor.Read<std::uint32_t>();
        at.offset = cursor.pos();
        at.size = length;
        cursor.Skip(length, 1);
      } else if (field.kind == PrimitiveKind::kString) {
        WalkField(field, &cursor, 0, &ignored);  // arrays of strings: walked, not readable
        ignored.clear();
      } else {
        const std::uint64_t count =
            field.is_sequence ? cursor.Read<std::uint32_t>() : field.element_count();
        cursor.Align(element);
        at.offset = cursor.pos();
        at.size = static_cast<std::size_t>(count) * element;
        cursor.Skip(at.size, element);
      }
      fields_.push_back(at);
    }
  } catch (const OutOfData&) {
    *error = "payload of " + std::to_string(payload.size()) + " bytes is too short for " +
             schema.scoped_name;
    fields_.clear();
    return false;
  }
  return true;
}

const CdrFields::Located* CdrFields::Find(std::string_view name) const {
  for (const Located& at : fields_) {
    if (at.field->name == name) return &at;
  }
  return nullptr;
}

std::optional<std::int64_t> CdrFields::Integer(std::string_view name) const {
  const Located* at = Find(name);
  if (at == nullptr || at->field->is_sequence || !at->field->dims.empty()) return std::nullopt;
  const PrimitiveKind kind = at->field->kind;
  if (kind == PrimitiveKind::kFloat || kind == PrimitiveKind::kDouble ||
      kind == PrimitiveKind::kString || kind == PrimitiveKind::kStruct) {
    return std::nullopt;
  }
  CdrCursor cursor(body_.subspan(at->offset, at->size), little_endian_);
  switch (kind) {
    case PrimitiveKind::kInt8: return cursor.Read<std::int8_t>();
    case PrimitiveKind::kInt16: return cursor.Read<std::int16_t>();
    case PrimitiveKind::kUint16: return cursor.Read<std::uint16_t>();
    case PrimitiveKind::kInt32: return cursor.Read<std::int32_t>();
    case PrimitiveKind::kUint32: return cursor.Read<std::uint32_t>();
    case PrimitiveKind::kInt64: return cursor.Read<std::int64_t>();
    case PrimitiveKind::kUint64: return static_cast<std::int64_t>(cursor.Read<std::uint64_t>());
    default: return cursor.Read<std::uint8_t>();  // bool, char, uint8
  }
}

std::optional<std::string_view> CdrFields::Text(std::string_view name) const {
  const Located* at = Find(name);
  if (at == nullptr) return std::nullopt;
  const bool chars = at->field->kind == PrimitiveKind::kChar && !at->field->is_sequence;
  const bool string = at->field->kind == PrimitiveKind::kString && at->field->dims.empty();
  if (!chars && !string) return std::nullopt;
  std::string_view text(reinterpret_cast<const char*>(body_.data() + at->offset), at->size);
  const std::size_t nul = text.find('\0');
  return nul == std::string_view::npos ? text : text.substr(0, nul);
}

std::optional<std::span<const std::uint8_t>> CdrFields::Bytes(std::string_view name) const {
  const Located* at = Find(name);
  if (at == nullptr || at->field->kind != PrimitiveKind::kUint8) return std::nullopt;
  return body_.subspan(at->offset, at->size);
}

}  // namespace flowindi::ground_station
