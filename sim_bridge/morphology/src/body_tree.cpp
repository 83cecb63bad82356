#include "body_tree.h"

#include <cctype>
#include <set>

namespace amorph::sim::detail {
namespace {

struct Open {
  std::string tag;
  int body = -1;  // index into names when tag == "body"
};

int line_of(std::string_view xml, size_t at) {
  int line = 1;
  for (size_t i = 0; i < at && i < xml.size(); ++i) line += xml[i] == '\n';
  return line;
}

bool fail(std::string* error, std::string_view xml, size_t at, const std::string& what) {
  *error = "MJCF line " + std::to_string(line_of(xml, at)) + ": " + what;
  return false;
}

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == ':' ||
         c == '.';
}

}  // namespace

bool scan_body_tree(std::string_view xml, BodyTree* out, std::string* error) {
  BodyTree tree;
  std::vector<Open> stack;
  std::set<std::string> seen;
  int roots = 0;
  size_t i = 0;
  while ((i = xml.find('<', i)) != std::string_view::npos) {
    const size_t start = i;
    auto skip_to = [&](std::string_view end, const char* what) {
      const size_t e = xml.find(end, i);
      if (e == std::string_view::npos)
        return fail(error, xml, start, std::string("unterminated ") + what);
      i = e + end.size();
      return true;
    };
    if (xml.compare(i, 4, "<!--") == 0) {
      if (!skip_to("-->", "comment")) return false;
      continue;
    }
    if (xml.compare(i, 9, "<![CDATA[") == 0) {
      if (!skip_to("]]>", "CDATA section")) return false;
      continue;
    }
    if (xml.compare(i, 2, "<?") == 0) {
      if (!skip_to("?>", "processing instruction")) return false;
      continue;
    }
    if (xml.compare(i, 2, "<!") == 0) {
      if (!skip_to(">", "declaration")) return false;
      continue;
    }
    const bool closing = i + 1 < xml.size() && xml[i + 1] == '/';
    i += closing ? 2 : 1;
    const size_t name_start = i;
    while (i < xml.size() && is_name_char(xml[i])) ++i;
    const std::string tag(xml.substr(name_start, i - name_start));
    if (tag.empty()) return fail(error, xml, start, "'<' not followed by an element name");
    // Attributes up to the tag's end; quoted values may hold '>' and '/'.
    std::string body_name;
    bool has_name = false, self_closing = false;
    for (;;) {
      while (i < xml.size() && std::isspace(static_cast<unsigned char>(xml[i]))) ++i;
      if (i >= xml.size()) return fail(error, xml, start, "unterminated <" + tag + "> tag");
      if (xml[i] == '>') {
        ++i;
        break;
      }
      if (xml[i] == '/' && i + 1 < xml.size() && xml[i + 1] == '>') {
        self_closing = true;
        i += 2;
        break;
      }
      const size_t key_start = i;
      while (i < xml.size() && is_name_char(xml[i])) ++i;
      const std::string key(xml.substr(key_start, i - key_start));
      while (i < xml.size() && std::isspace(static_cast<unsigned char>(xml[i]))) ++i;
      if (key.empty() || closing || i >= xml.size() || xml[i] != '=')
        return fail(error, xml, start,
                    "malformed <" + std::string(closing ? "/" : "") + tag + "> tag");
      ++i;
      while (i < xml.size() && std::isspace(static_cast<unsigned char>(xml[i]))) ++i;
      if (i >= xml.size() || (xml[i] != '"' && xml[i] != '\''))
        return fail(error, xml, start, "attribute '" + key + "' of <" + tag + "> is not quoted");
      const char quote = xml[i++];
      const size_t value_end = xml.find(quote, i);
      if (value_end == std::string_view::npos)
        return fail(error, xml, start, "unterminated value of attribute '" + key + "'");
      if (key == "name") {
        body_name = std::string(xml.substr(i, value_end - i));
        has_name = true;
      }
      i = value_end + 1;
    }
    if (closing) {
      if (stack.empty() || stack.back().tag != tag)
        return fail(
            error, xml, start,
            "</" + tag + "> closes " + (stack.empty() ? "nothing" : "<" + stack.back().tag + ">"));
      stack.pop_back();
      continue;
    }
    Open open{tag, -1};
    if (tag == "body") {
      int parent = -1;
      bool in_worldbody = false;
      for (auto it = stack.rbegin(); it != stack.rend(); ++it) {
        if (it->tag == "body") {
          parent = it->body;
          break;
        }
        if (it->tag == "worldbody") in_worldbody = true;
      }
      if (parent < 0 && !in_worldbody) return fail(error, xml, start, "<body> outside <worldbody>");
      const int number = static_cast<int>(tree.names.size()) + 1;
      if (!has_name || body_name.empty())
        return fail(error, xml, start,
                    "body number " + std::to_string(number) +
                        " has no name (limbs are identified by name)");
      if (!seen.insert(body_name).second)
        return fail(error, xml, start, "two bodies are named '" + body_name + "'");
      if (parent < 0) ++roots;
      open.body = static_cast<int>(tree.names.size());
      tree.names.push_back(body_name);
      tree.parents.push_back(parent);
    }
    if (!self_closing) stack.push_back(std::move(open));
  }
  if (!stack.empty())
    return fail(error, xml, xml.size(), "<" + stack.back().tag + "> is never closed");
  if (roots != 1) {
    *error = "expected exactly one body directly under <worldbody> (the torso), found " +
             std::to_string(roots);
    return false;
  }
  *out = std::move(tree);
  return true;
}

}  // namespace amorph::sim::detail
