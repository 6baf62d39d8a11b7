// A small blocking HTTP/WebSocket client on Boost.Beast (see http_client.hpp).
#include "http_client.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <stdexcept>

namespace pivot::gui::client {
namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

namespace {
std::chrono::milliseconds millis(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1e3)); }

tcp::endpoint endpointOf(const std::string& host, int port) {
  return {net::ip::make_address(host == "localhost" ? "127.0.0.1" : host), static_cast<unsigned short>(port)};
}

HttpReply toReply(http::response<http::string_body>& response) {
  HttpReply reply;
  reply.status = static_cast<int>(response.result_int());
  reply.body = std::move(response.body());
  for (const auto& field : response) {
    std::string name(field.name_string());
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    reply.headers[name] = std::string(field.value());
  }
  return reply;
}

/// Connects, writes @p write (a callable that starts the async write), reads one response.
template <class StartWrite>
HttpReply exchange(const std::string& host, int port, double timeout_s, StartWrite start_write) {
  net::io_context ioc;
  beast::tcp_stream stream(ioc);
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(256 * 1024 * 1024);
  HttpReply reply;
  stream.expires_after(millis(timeout_s));
  stream.async_connect(endpointOf(host, port), [&](beast::error_code ec) {
    if (ec) {
      reply.error = "connect: " + ec.message();
      return;
    }
    start_write(stream, [&](beast::error_code wec, std::size_t) {
      if (wec) {
        reply.error = "write: " + wec.message();
        // The server may have answered and closed before reading everything: try to read anyway.
      }
      http::async_read(stream, buffer, parser, [&](beast::error_code rec, std::size_t) {
        if (rec) {
          reply.error = (reply.error.empty() ? "" : reply.error + "; ") + "read: " + rec.message();
          return;
        }
        reply = toReply(parser.get());
      });
    });
  });
  ioc.run();
  return reply;
}
}  // namespace

std::string HttpReply::header(const std::string& name) const {
  std::string key = name;
  std::transform(key.begin(), key.end(), key.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const auto it = headers.find(key);
  return it == headers.end() ? std::string() : it->second;
}

HttpReply HttpClient::get(const std::string& target, const Headers& headers) { return request("GET", target, headers, ""); }

HttpReply HttpClient::post(const std::string& target, const std::string& body, const std::string& content_type, const Headers& headers) {
  Headers h = headers;
  if (!content_type.empty()) h.emplace_back("Content-Type", content_type);
  return request("POST", target, h, body);
}

HttpReply HttpClient::request(const std::string& method, const std::string& target, const Headers& headers, const std::string& body) {
  auto message = std::make_shared<http::request<http::string_body>>();
  message->method_string(method);
  message->target(target);
  message->version(11);
  bool has_host = false;
  for (const auto& [name, value] : headers) {
    message->set(name, value);
    std::string n = name;
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    has_host = has_host || n == "host";
  }
  if (!has_host) message->set(http::field::host, host_ + ":" + std::to_string(port_));
  message->set(http::field::connection, "close");
  message->body() = body;
  if (!body.empty() || method == "POST") message->prepare_payload();
  return exchange(host_, port_, timeout_s_, [message](beast::tcp_stream& stream, auto done) {
    http::async_write(stream, *message, [message, done](beast::error_code ec, std::size_t n) { done(ec, n); });
  });
}

HttpReply HttpClient::raw(const std::string& bytes) {
  auto data = std::make_shared<std::string>(bytes);
  return exchange(host_, port_, timeout_s_, [data](beast::tcp_stream& stream, auto done) {
    net::async_write(stream, net::buffer(*data), [data, done](beast::error_code ec, std::size_t n) { done(ec, n); });
  });
}

int HttpClient::stream(const std::string& target, const Headers& headers, const std::function<bool(std::string_view)>& on_data) {
  net::io_context ioc;
  beast::tcp_stream stream(ioc);
  std::string request = "GET " + target + " HTTP/1.1\r\nHost: " + host_ + ":" + std::to_string(port_) + "\r\n";
  for (const auto& [name, value] : headers) request += name + ": " + value + "\r\n";
  request += "\r\n";
  int status = 0;
  std::string first;
  std::array<char, 16384> chunk{};
  std::function<void()> read_more = [&] {
    stream.expires_after(millis(timeout_s_));
    stream.async_read_some(net::buffer(chunk), [&](beast::error_code ec, std::size_t n) {
      if (ec) return;
      const std::string_view data(chunk.data(), n);
      if (status == 0) {
        first.append(data);
        if (first.size() >= 12 && first.rfind("HTTP/1.", 0) == 0) status = std::atoi(first.c_str() + 9);
      }
      if (on_data(data)) read_more();
    });
  };
  stream.expires_after(millis(timeout_s_));
  stream.async_connect(endpointOf(host_, port_), [&](beast::error_code ec) {
    if (ec) return;
    net::async_write(stream, net::buffer(request), [&](beast::error_code wec, std::size_t) {
      if (!wec) read_more();
    });
  });
  ioc.run();
  return status;
}

// ---------------------------------------------------------------------------------------------------------
struct WsClient::Impl {
  net::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  beast::flat_buffer buffer;
  bool open = false;
};

WsClient::WsClient() : impl_(std::make_unique<Impl>()) {}
WsClient::~WsClient() { close(); }

void WsClient::connect(int port, const std::string& target, const Headers& headers, double timeout_s) {
  Impl& s = *impl_;
  beast::error_code result = net::error::timed_out;
  auto& lowest = beast::get_lowest_layer(s.ws);
  lowest.expires_after(millis(timeout_s));
  lowest.async_connect(endpointOf("127.0.0.1", port), [&](beast::error_code ec) {
    if (ec) {
      result = ec;
      return;
    }
    s.ws.set_option(websocket::stream_base::decorator([headers](websocket::request_type& request) {
      for (const auto& [name, value] : headers) request.set(name, value);
    }));
    s.ws.async_handshake("127.0.0.1:" + std::to_string(port), target, [&](beast::error_code hec) { result = hec; });
  });
  s.ioc.restart();
  s.ioc.run();
  if (result) throw std::runtime_error("WebSocket connect to " + target + ": " + result.message());
  lowest.expires_never();
  s.open = true;
}

void WsClient::send(const nlohmann::json& message) {
  Impl& s = *impl_;
  if (!s.open) throw std::runtime_error("WebSocket not open");
  const std::string text = message.dump();
  beast::error_code ec;
  s.ws.text(true);
  s.ws.write(net::buffer(text), ec);
  if (ec) throw std::runtime_error("WebSocket send: " + ec.message());
}

std::optional<nlohmann::json> WsClient::receive(double timeout_s) {
  Impl& s = *impl_;
  if (!s.open) return std::nullopt;
  bool done = false;
  beast::error_code result;
  s.ws.async_read(s.buffer, [&](beast::error_code ec, std::size_t) {
    done = true;
    result = ec;
  });
  s.ioc.restart();
  s.ioc.run_for(millis(timeout_s));
  if (!done) {
    beast::get_lowest_layer(s.ws).socket().cancel();
    s.ioc.restart();
    s.ioc.run();
    s.open = false;  // a cancelled read leaves the stream unusable
    return std::nullopt;
  }
  if (result) {
    s.open = false;
    return std::nullopt;
  }
  const std::string text = beast::buffers_to_string(s.buffer.data());
  s.buffer.consume(s.buffer.size());
  auto parsed = nlohmann::json::parse(text, nullptr, false);
  if (parsed.is_discarded()) return nlohmann::json(text);
  return parsed;
}

void WsClient::drop() {
  Impl& s = *impl_;
  beast::error_code ec;
  beast::get_lowest_layer(s.ws).socket().close(ec);
  s.open = false;
}

void WsClient::close() {
  Impl& s = *impl_;
  if (!s.open) return;
  beast::error_code ec;
  s.ws.close(websocket::close_code::normal, ec);
  s.open = false;
}

}  // namespace pivot::gui::client
